#pragma once
// A config file that reaches up into the command line: Rooms test fixture.
#include "apps/cli/commands.hpp"
