// Fixture of Layering.AppsRoomsCheckRefusesAFileItCannotRead: a fragment of
// a room with an extension the check does not read, whose includes would go
// unchecked. Never compiled.
#include "apps/cli/commands.hpp"
