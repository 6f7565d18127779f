<?xml version='1.0' encoding='UTF-8'?>
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="FDI" containers="1">
   <Container>
    <DockSplitter orientation="-" count="4" sizes="0.25;0.25;0.25;0.25">
     <DockSplitter orientation="|" count="2" sizes="0.5;0.5">
      <DockArea name="Test statistic (LLR) against B">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <range left="0" right="1" bottom="0" top="1"/>
        <limitY/>
        <curve name="/redundant_imu_fdi/health/llr[0]" color="#1f77b4"/>
        <curve name="/redundant_imu_fdi/health/llr[1]" color="#ff7f0e"/>
        <curve name="/redundant_imu_fdi/health/llr[2]" color="#2ca02c"/>
        <curve name="/redundant_imu_fdi/health/llr[3]" color="#d62728"/>
        <curve name="/redundant_imu_fdi/health/llr[4]" color="#9467bd"/>
        <curve name="/redundant_imu_fdi/health/llr[5]" color="#8c564b"/>
        <curve name="/redundant_imu_fdi/health/threshold" color="#000000"/>
       </plot>
      </DockArea>
      <DockArea name="Fused angular rate (rad/s)">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <range left="0" right="1" bottom="0" top="1"/>
        <limitY/>
        <curve name="/redundant_imu_fdi/fused_imu/angular_velocity/x" color="#1f77b4"/>
        <curve name="/redundant_imu_fdi/fused_imu/angular_velocity/y" color="#ff7f0e"/>
        <curve name="/redundant_imu_fdi/fused_imu/angular_velocity/z" color="#2ca02c"/>
       </plot>
      </DockArea>
     </DockSplitter>
     <DockSplitter orientation="|" count="2" sizes="0.5;0.5">
      <DockArea name="Raw parity p = V m (rad/s)">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <range left="0" right="1" bottom="0" top="1"/>
        <limitY/>
        <curve name="/redundant_imu_fdi/health/parity[0]" color="#1f77b4"/>
        <curve name="/redundant_imu_fdi/health/parity[1]" color="#ff7f0e"/>
        <curve name="/redundant_imu_fdi/health/parity[2]" color="#2ca02c"/>
        <curve name="/redundant_imu_fdi/health/parity[3]" color="#d62728"/>
        <curve name="/redundant_imu_fdi/health/parity[4]" color="#9467bd"/>
        <curve name="/redundant_imu_fdi/health/parity[5]" color="#8c564b"/>
       </plot>
      </DockArea>
      <DockArea name="Modified parity (rad/s)">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <range left="0" right="1" bottom="0" top="1"/>
        <limitY/>
        <curve name="/redundant_imu_fdi/health/modified_parity[0]" color="#1f77b4"/>
        <curve name="/redundant_imu_fdi/health/modified_parity[1]" color="#ff7f0e"/>
        <curve name="/redundant_imu_fdi/health/modified_parity[2]" color="#2ca02c"/>
        <curve name="/redundant_imu_fdi/health/modified_parity[3]" color="#d62728"/>
        <curve name="/redundant_imu_fdi/health/modified_parity[4]" color="#9467bd"/>
        <curve name="/redundant_imu_fdi/health/modified_parity[5]" color="#8c564b"/>
       </plot>
      </DockArea>
     </DockSplitter>
     <DockSplitter orientation="|" count="2" sizes="0.5;0.5">
      <DockArea name="Controlled parity (rad/s)">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <range left="0" right="1" bottom="0" top="1"/>
        <limitY/>
        <curve name="/redundant_imu_fdi/health/controlled_parity[0]" color="#1f77b4"/>
        <curve name="/redundant_imu_fdi/health/controlled_parity[1]" color="#ff7f0e"/>
        <curve name="/redundant_imu_fdi/health/controlled_parity[2]" color="#2ca02c"/>
        <curve name="/redundant_imu_fdi/health/controlled_parity[3]" color="#d62728"/>
        <curve name="/redundant_imu_fdi/health/controlled_parity[4]" color="#9467bd"/>
        <curve name="/redundant_imu_fdi/health/controlled_parity[5]" color="#8c564b"/>
       </plot>
      </DockArea>
      <DockArea name="Active sensors (1 = in use)">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <range left="0" right="1" bottom="0" top="1"/>
        <limitY/>
        <curve name="/redundant_imu_fdi/health/active[0]" color="#1f77b4"/>
        <curve name="/redundant_imu_fdi/health/active[1]" color="#ff7f0e"/>
        <curve name="/redundant_imu_fdi/health/active[2]" color="#2ca02c"/>
        <curve name="/redundant_imu_fdi/health/active[3]" color="#d62728"/>
        <curve name="/redundant_imu_fdi/health/active[4]" color="#9467bd"/>
        <curve name="/redundant_imu_fdi/health/active[5]" color="#8c564b"/>
       </plot>
      </DockArea>
     </DockSplitter>
     <DockSplitter orientation="|" count="2" sizes="0.5;0.5">
      <DockArea name="Isolation events: sensor index (-1: not isolable)">
       <plot mode="TimeSeries" style="Dots" flip_x="false" flip_y="false">
        <range left="0" right="1" bottom="0" top="1"/>
        <limitY/>
        <curve name="/redundant_imu_fdi/isolation_events/sensor_index" color="#d62728"/>
       </plot>
      </DockArea>
      <DockArea name="Isolation events: LLR and B at the decision">
       <plot mode="TimeSeries" style="Dots" flip_x="false" flip_y="false">
        <range left="0" right="1" bottom="0" top="1"/>
        <limitY/>
        <curve name="/redundant_imu_fdi/isolation_events/llr" color="#1f77b4"/>
        <curve name="/redundant_imu_fdi/isolation_events/threshold" color="#000000"/>
       </plot>
      </DockArea>
     </DockSplitter>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="DataLoad MCAP"/>
  <plugin ID="ROS2 Topic Subscriber">
   <use_header_stamp value="false"/>
   <discard_large_arrays value="true"/>
   <max_array_size value="100"/>
   <boolean_strings_to_number value="true"/>
   <remove_suffix_from_strings value="true"/>
   <selected_topics value="/redundant_imu_fdi/fused_imu;/redundant_imu_fdi/health;/redundant_imu_fdi/isolation_events"/>
  </plugin>
 </Plugins>
 <previouslyLoaded_Datafiles/>
 <previouslyLoaded_Streamer name="ROS2 Topic Subscriber"/>
 <customMathEquations/>
 <snippets/>
</root>
