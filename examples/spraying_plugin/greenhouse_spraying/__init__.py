"""gh-bt behaviours for a spraying robot (a plugin: see docs/extending.md)."""
