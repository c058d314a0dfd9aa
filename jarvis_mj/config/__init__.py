"""Configuration as data: scenarios (``scenario``, TOML in ``scenarios/``), the robot's variants
(``variants``, ``variants/``), the benchmark's splits (``splits``, ``splits/``) and how a TOML
table becomes a config dataclass, its sections as sub-tables (``tables``)."""
