"""gh-bt: behaviour-tree mission executive and control toolbox for pipe-rail greenhouse robots."""

__version__ = "0.1.0"
