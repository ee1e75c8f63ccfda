"""progport: natural-language manipulation instructions -> typed programs -> robot actions (ProgramPort)."""

__version__ = "0.1.0"
