# Modules in dependency order: algorithms first (they know no hardware), the daemon last.
add_subdirectory(core)
add_subdirectory(mission)
add_subdirectory(weather)
add_subdirectory(vision)
add_subdirectory(sim)
add_subdirectory(capture)
add_subdirectory(record)
add_subdirectory(daemon)
