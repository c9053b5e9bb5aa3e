"""orni: orchestration layer (CLI, launcher, campaign, reports) on top of orni_sim and orni_control."""
__version__ = "0.1.0"
