"""The simulated world: the cell and the person's body (``scene``, ``body``), the person's
behaviour (``human``), the physics step with the world's own rules (``world``) and the sensors
a real robot would have (``sensors``: depth camera, skeleton tracker)."""
