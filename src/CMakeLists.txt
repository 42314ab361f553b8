# Modules in dependency order: algorithms first (they know no hardware), the daemon last.
add_subdirectory(core)
add_subdirectory(record)
add_subdirectory(daemon)
