// Fixture of Layering.ConfigCheckRefusesAWrite: a configuration reader that
// writes the defaults it resolved back to disk, beside the reading it may
// do. Never compiled.
#include <fstream>

namespace fixture {
void read_and_write(const char* path) {
  std::ifstream in(path);
  std::ofstream out(std::string(path) + ".resolved");
}
}  // namespace fixture
