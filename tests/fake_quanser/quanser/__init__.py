"""A stand-in for Quanser's ``quanser`` package, for drrs's tests only."""
