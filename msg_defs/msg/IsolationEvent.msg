# One isolation (or not-isolable detection) decided by redundant_imu_fdi.
# Published reliable + transient-local so that a late dashboard receives every event.

uint8 REASON_SPRT = 0           # a sequential test crossed its threshold (test: which)
uint8 REASON_TIMEOUT = 1        # the sensor was silent longer than sensor_timeout
uint8 REASON_INVALID_DATA = 2   # too many consecutive non-finite / saturated samples
uint8 REASON_DETECTED_NOT_ISOLABLE = 3  # a fault was detected with 4 sensors left: not isolable
uint8 REASON_PERSISTED = 4     # re-isolated at start from the event log (persist_isolations)
uint8 REASON_CLOCK = 5         # its stamps stayed off the other sensors' (bad clock, jump)
uint8 REASON_INCONSISTENT = 6  # more alarms than one fault explains: nothing isolated (index -1)

uint8 CAPABILITY_ISOLATION = 0      # 5 or more sensors remain: single faults are isolable
uint8 CAPABILITY_DETECTION_ONLY = 1 # 4 sensors remain: faults are detected, not isolated
uint8 CAPABILITY_NONE = 2           # 3 or fewer remain: fused rate only, no FDI

std_msgs/Header header           # stamp: the epoch (sample instant) of the decision
string sensor_kind               # "gyro" or "accel" (issue 10): which Monitor decided, what sensor_index indexes
int32 sensor_index               # 0-based index in sensor_names (gyro) or accel_names (accel); -1 when not isolable
string sensor_name               # empty when not isolable
string device                    # the device (IMU) of the sensor: device_names, else its topic
uint8 reason                     # one of REASON_*
string reason_text               # "sprt", "timeout", "invalid_data", "detected_not_isolable", "persisted", "clock", "inconsistent"
float64 llr                      # the deciding test's statistic at the decision (0 for timeout / invalid data)
float64 threshold                # the deciding test's threshold in force (B, or B_b for the block test)
string threshold_source         # "exact": B is the designed one (or given); "bound": the conservative bound in force until the design was ready (never below it)
string test                     # which test decided, so what llr and threshold are: "sample" (the per-sample test: its statistic, B), "block" (the low-frequency test, block_time: its S, B_b); "" for timeout, invalid data, clock, persisted
builtin_interfaces/Time onset    # estimated fault onset: last reset of that sensor's CUSUM
string[] active_sensors          # names of the sensors of that kind still in use after this event
uint8 capability                 # one of CAPABILITY_*, after this event (of that kind's set)
string capability_text           # "isolation", "detection_only", "none"
