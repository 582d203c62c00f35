// Fixture of Layering.AppsRoomsCheckRefusesARelativeUpwardInclude: the study
// room reaching up into the command line by a path relative to itself, which
// compiles (the including file's folder is searched first). Never compiled.
#include "../cli/commands.hpp"
