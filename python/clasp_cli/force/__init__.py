"""Force characterisation (SPEC 6): the sweep protocol, its analysis, detachment statistics."""
