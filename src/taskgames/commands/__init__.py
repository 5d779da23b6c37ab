"""Pieces of the command line shared by its commands (``taskgames.cli`` wires them)."""
