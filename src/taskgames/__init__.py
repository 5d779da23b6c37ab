"""taskgames: games with a purpose for robot task models, and action models with features."""

__version__ = "0.1.0"
