"""Configuration as data: scenarios (``scenario``, TOML in ``scenarios/``), the robot's variants
(``variants``, ``variants/``) and the benchmark's splits (``splits/``)."""
