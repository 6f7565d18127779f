"""Monte Carlo studies (Figs. 10-11)."""
from redundant_imu_fdi.mc.montecarlo import Protocol, run_study, Study, write_outputs

__all__ = ['Protocol', 'Study', 'run_study', 'write_outputs']
