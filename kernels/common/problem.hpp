#pragma once
// What is wrong with a set of options, and where: the one validation idiom
// of the project. Every options struct answers
//
//     bool IsValid(Problem* problem = nullptr) const;
//
// (Ceres' Options::IsValid, with the failing key carried beside the text).
// `key` is the name a user sets, relative to the struct ("frames",
// "residual.ridge", "damage[2].severity"); a caller that knows where the
// struct came from prefixes it (Problem::under) and names the file or flag,
// so no message is ever parsed back into its key. `what` reads after the
// key: "0.7: must lie in (0, 1)". Two spellings of the same problem exist:
// message() ("overlap: 0.7: must ..."; a file names the key and its line
// instead) and phrase() ("far 0: must ...", as a command line spells a
// flag and its value and the stats layer its options).
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>

namespace driveby {

struct Problem {
  std::string key;   ///< dotted key of the option at fault, relative to the checked struct; empty: the whole
  std::string what;  ///< why, to be read after the key

  /// "key: what", or `what` alone when no key is named.
  std::string message() const { return key.empty() ? what : key + ": " + what; }
  /// "key what", or `what` alone when no key is named.
  std::string phrase() const { return key.empty() ? what : key + " " + what; }
  /// The same problem seen from an enclosing struct or section: `prefix.key`.
  Problem under(std::string_view prefix) const {
    if (prefix.empty()) return *this;
    return {key.empty() ? std::string(prefix) : std::string(prefix) + "." + key, what};
  }
};

/// For IsValid's bodies: sets *out (when given) and returns false.
inline bool fail(Problem* out, std::string key, std::string what) {
  if (out) *out = Problem{std::move(key), std::move(what)};
  return false;
}

/// For an enclosing IsValid whose member `prefix` failed with *out: the
/// problem seen from the enclosing struct (Problem::under); returns false.
inline bool fail_under(Problem* out, std::string_view prefix) {
  if (out) *out = out->under(prefix);
  return false;
}

/// For callers that cannot go on: throws std::invalid_argument with
/// "context: " and the problem as `spell` writes it (message(): "key: what")
/// when `options` is not valid.
template <class Options>
void require_valid(const Options& options, std::string_view context,
                   std::string (Problem::*spell)() const = &Problem::message) {
  Problem p;
  if (!options.IsValid(&p)) {
    const std::string text = (p.*spell)();
    throw std::invalid_argument(context.empty() ? text : std::string(context) + ": " + text);
  }
}

/// As require_valid, with the problem's phrase(): "context: key what".
template <class Options>
void require_valid_phrase(const Options& options, std::string_view context) {
  require_valid(options, context, &Problem::phrase);
}

}  // namespace driveby
