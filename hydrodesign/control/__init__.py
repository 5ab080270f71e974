"""Control design for one actuator of a motion system (PHYSICS.md §6): the plant across the
stroke (:mod:`.plant`), loop analysis (:mod:`.loops`), the ΔP loop (:mod:`.dp_loop`)."""
