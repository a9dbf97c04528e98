"""Code written by `beltlab derive`. Never edit these files by hand."""
