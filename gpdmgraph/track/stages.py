"""The five stages of a particle-filter frame, named alike everywhere (filter, run files, REST
API, app). A leaf module, so that run files can name them without importing the filter."""

STAGES = ("likelihood", "resampling", "inter_transition", "intra_transition", "mapping")
"""The five steps of a frame, in order."""
