#include "apps/cli/commands.hpp"

namespace driveby::app {

namespace {
int g_exit_code = 0;
}

void set_exit_code(int code) { g_exit_code = code; }
int last_exit_code() { return g_exit_code; }

void register_all_commands(CLI::App& app) {
  register_simulate_command(app);
  register_modes_command(app);
  register_mfcc_commands(app);
  register_study_command(app);
  register_analyze_command(app);
}

}  // namespace driveby::app
