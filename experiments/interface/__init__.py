"""The Python front door and the command line."""
