"""twin: the Mitsuba digital twin of the workbench."""
