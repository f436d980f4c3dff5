"""Controllers: the IOL law, outer loops and complete designs."""
