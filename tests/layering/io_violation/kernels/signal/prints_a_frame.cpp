// Fixture of Layering.KernelsCheckRefusesIo: a kernel that prints, beside
// what stays allowed (formatting into memory, std::cout named in a comment).
// Never compiled.
#include <iostream>
#include <sstream>

#include "kernels/signal/framing.hpp"

namespace fixture {
void frame(double v, char (&buf)[32]) {
  std::snprintf(buf, sizeof buf, "%g", v);  // into memory, not std::cout
  std::ostringstream text;
  text << v;
  std::cout << text.str() << '\n';
}
}  // namespace fixture
