// A Python-module source that reaches into the command line: Rooms test fixture.
#include "apps/cli/commands.hpp"
