#pragma once
// Running the built driveby binary from tests: a command's exit code, stdout
// and stderr, and files in a scratch directory. The binary's path is the
// compile definition DRIVEBY_BINARY (tests/CMakeLists.txt).
#include <gtest/gtest.h>
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace driveby::test {

namespace fs = std::filesystem;

struct CommandResult {
  int code = -1;  ///< exit status, -1 if the process did not exit normally
  std::string out, err;
};

inline std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline fs::path write_file(const fs::path& dir, const std::string& name, const std::string& text) {
  const fs::path p = dir / name;
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

/// `env driveby args`, stdout and stderr captured through files in `scratch`.
inline CommandResult run_driveby(const std::string& args, const fs::path& scratch, const std::string& env = "") {
  const std::string tag = std::to_string(::getpid());
  const fs::path out = scratch / ("stdout_" + tag + ".txt"), err = scratch / ("stderr_" + tag + ".txt");
  std::string cmd = env;
  cmd.append(" '").append(DRIVEBY_BINARY).append("' ").append(args);
  cmd.append(" > '").append(out.string()).append("' 2> '").append(err.string()).append("'");
  const int status = std::system(cmd.c_str());
  CommandResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

/// Starts `argv` (argv[0]: the program's path) in the background, its stdout
/// and stderr into `log`; returns its pid.
inline pid_t spawn_logged(std::vector<std::string> argv, const fs::path& log) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    std::vector<char*> args;
    for (auto& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    ::execv(args[0], args.data());
    ::_exit(127);
  }
  return pid;
}

/// `driveby study` on the study file `text` (written to dir/bad.toml) must
/// exit 2 with a message naming the file, `key` and (unless empty) `what`,
/// and write nothing.
inline void expect_study_refused(const fs::path& dir, const std::string& text, const std::string& key,
                                 const std::string& what = "") {
  const fs::path cfg = write_file(dir, "bad.toml", text);
  const fs::path out = dir / "bad_out";
  const CommandResult r = run_driveby("study " + cfg.string() + " --out " + out.string() + " --quiet", dir);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find(cfg.string()), std::string::npos) << "must name the file: " << r.err;
  EXPECT_NE(r.err.find(key), std::string::npos) << "must name '" << key << "': " << r.err;
  if (!what.empty()) {
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
  }
  EXPECT_FALSE(fs::exists(out)) << "nothing may be written for a bad file";
}

/// A fresh directory under the system temp dir, unique per process and name.
inline fs::path fresh_scratch_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("driveby_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// Fixture of the CLI tests: a fresh scratch directory per test, named
/// `<prefix><test name>`, removed afterwards; write() puts a file into it.
class ScratchDirTest : public ::testing::Test {
 protected:
  explicit ScratchDirTest(std::string prefix) : prefix_(std::move(prefix)) {}
  void SetUp() override {
    dir_ = fresh_scratch_dir(prefix_ + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& text) { return write_file(dir_, name, text); }

  fs::path dir_;

 private:
  std::string prefix_;
};

/// Fixture of the `driveby study` tests: run() a study quietly, samples()
/// of a study file's text, expect_bad() for a file that must exit 2 naming
/// the file and the key and leave nothing behind.
class StudyCliTest : public ScratchDirTest {
 protected:
  explicit StudyCliTest(std::string prefix) : ScratchDirTest(std::move(prefix)) {}
  CommandResult run(const std::string& args, const std::string& env = "") {
    return run_driveby("study " + args + " --quiet", dir_, env);
  }
  std::string samples(const std::string& text, const std::string& name, const std::string& opts = "--threads 2") {
    const fs::path cfg = write(name + ".toml", text);
    const fs::path out = dir_ / name;
    const CommandResult r = run(cfg.string() + " --out " + out.string() + " " + opts);
    EXPECT_EQ(r.code, 0) << r.err;
    return slurp(out / "samples.csv");
  }
  void expect_bad(const std::string& text, const std::string& key, const std::string& what) {
    expect_study_refused(dir_, text, key, what);
  }
};

}  // namespace driveby::test
