# Modules in dependency order: algorithms first (they know no hardware), the daemon last.
add_subdirectory(core)
add_subdirectory(slam)
add_subdirectory(features)
add_subdirectory(sim)
add_subdirectory(daemon)
