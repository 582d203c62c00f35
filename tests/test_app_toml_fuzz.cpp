// A fuzz pass over the TOML reader (issue 29): random mutations of the
// examples' configuration files (bytes flipped, TOML punctuation inserted,
// spans deleted, duplicated or cut, brackets repeated), a fixed seed, a few
// thousand cases. Each must parse or be refused with an InputError naming
// the file - never crash, hang or leak another exception - and a parsed
// document must go through the strict readers the same way.
#include "apps/input_error.hpp"
#include "apps/simulation_config.hpp"
#include "apps/toml_reader.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
namespace app = driveby::app;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// One random edit of `text`.
void mutate(std::string& text, std::mt19937_64& rng) {
  static const std::string punctuation = "[]{}\"'=#.,\n\\\t 0123456789e+-_:TZ\r";
  auto below = [&](std::size_t n) { return n == 0 ? std::size_t{0} : static_cast<std::size_t>(rng() % n); };
  const std::size_t at = below(text.size() + 1);
  switch (rng() % 7) {
    case 0:
      if (at < text.size()) text[at] = static_cast<char>(rng() & 0xff);
      break;
    case 1: text.insert(at, 1, punctuation[below(punctuation.size())]); break;
    case 2: text.erase(at, 1 + below(16)); break;
    case 3: {  // a span copied elsewhere
      const std::size_t from = below(text.size()), len = 1 + below(64);
      text.insert(at, text.substr(from, len));
      break;
    }
    case 4: text.resize(at); break;
    case 5: text.insert(at, std::string(1 + below(64), "[{"[rng() % 2])); break;
    default: text.insert(at, std::string(1 + below(8), static_cast<char>(rng() % 128))); break;
  }
}

}  // namespace

TEST(TomlFuzz, MutatedExamplesAreParsedOrRefusedNeverCrash) {
  const fs::path examples = fs::path(DRIVEBY_SOURCE_DIR) / "examples";
  std::vector<std::pair<std::string, std::string>> seeds;  // name, text
  for (const auto& e : fs::directory_iterator(examples))
    if (e.path().extension() == ".toml") seeds.emplace_back(e.path().filename().string(), slurp(e.path()));
  std::sort(seeds.begin(), seeds.end());
  ASSERT_GE(seeds.size(), 5u);
  std::mt19937_64 rng(29);
  const int cases = 3000;
  int parsed = 0, refused = 0, read = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < cases; ++k) {
    const auto& [name, original] = seeds[static_cast<std::size_t>(k) % seeds.size()];
    std::string text = original;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) mutate(text, rng);
    const std::string label = "fuzz/" + name;
    std::shared_ptr<const toml::value> doc;
    try {
      doc = std::make_shared<const toml::value>(app::parse_toml_text(text, label));
      ++parsed;
    } catch (const app::InputError& e) {
      ++refused;
      EXPECT_EQ(std::string(e.what()).rfind(label, 0), 0u) << "case " << k << ": must name the file: " << e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << "case " << k << " (" << name << "): not an InputError: " << e.what();
    }
    // The simulate files (they build no model before their checks pass) through the strict reader.
    if (doc && name.rfind("paper_", 0) == 0 && k % 8 == 0) {
      try {
        (void)app::load_simulation_config(doc, label, examples);
        ++read;
      } catch (const app::InputError&) {
      } catch (const std::invalid_argument&) {  // the model's own checks: exit 2 like an InputError
      } catch (const std::exception& e) {
        ADD_FAILURE() << "case " << k << " (" << name << "): the reader threw " << e.what();
      }
    }
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // Both outcomes occur: the mutations are neither all harmless nor all fatal.
  EXPECT_GT(parsed, cases / 10);
  EXPECT_GT(refused, cases / 10);
  RecordProperty("parsed", parsed);
  RecordProperty("refused", refused);
  RecordProperty("read", read);
  EXPECT_LT(seconds, 60.0) << "a few seconds on an idle machine";
}

TEST(TomlFuzz, DeepNestingIsRefusedBeforeTheParserRecurses) {
  std::string deep = "x = ";  // one bracket a line: the line-length bound does not apply
  for (int i = 0; i < 6000; ++i) deep += "[\n";
  for (int i = 0; i < 6000; ++i) deep += "]\n";
  try {
    (void)app::parse_toml_text("a = 1\n" + deep, "deep.toml");
    FAIL() << "6000 nested arrays were parsed";
  } catch (const app::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("deep.toml: line 34: arrays and inline tables nest deeper than 32"),
              std::string::npos)
        << e.what();
  }
  // 32 levels are allowed, in strings and comments any number.
  EXPECT_NO_THROW(app::parse_toml_text("x = " + std::string(32, '[') + std::string(32, ']') + "\n", "ok.toml"));
  EXPECT_NO_THROW(app::parse_toml_text("# " + std::string(100, '[') + "\nx = \"" + std::string(100, '{') +
                                           "\"\ny = '''\n" + std::string(100, '[') + "'''\nz = \"\\\"[[[[\"\n",
                                       "ok.toml"));
}
