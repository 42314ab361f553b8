# Modules in dependency order: algorithms first (they know no hardware), the daemon last.
add_subdirectory(core)
add_subdirectory(slope)
add_subdirectory(control)
add_subdirectory(sim)
add_subdirectory(daemon)
