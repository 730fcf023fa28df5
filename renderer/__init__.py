"""Everything that touches Mitsuba 3 / Dr.Jit: variant selection, YAML scene -> Mitsuba scene, the physical camera
plugin, targets and textures, rendering to radiance."""
