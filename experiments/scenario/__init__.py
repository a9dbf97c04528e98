"""The scenario: the TOML tables as typed, validated, immutable pydantic models, and their loading."""
