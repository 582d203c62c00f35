// Fixture of Layering.AppsRoomsCheckRefusesAnUnknownRoom: a folder of apps/
// that is no room of CheckRooms.cmake's list, so no rule holds its includes.
// Never compiled.
#include "apps/cli/commands.hpp"
