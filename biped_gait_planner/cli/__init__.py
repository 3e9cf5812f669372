"""The offline tool ``biped_gait``."""
