#pragma once
// Registration of the driveby subcommands. Each command lives in its own
// apps/cmd_*.cpp and adds itself to the CLI11 app; the callback stores its exit
// code (0 ok, 2 bad input, 1 internal failure) through set_exit_code.
#include "apps/common/input_error.hpp"
#include "apps/common/instruction_set_summary.hpp"
#include "kernels/simd/instruction_set.hpp"

#include <CLI/CLI.hpp>

#include <iostream>
#include <stdexcept>
#include <type_traits>

namespace driveby::app {

void register_all_commands(CLI::App& app);

void register_simulate_command(CLI::App& app);  // cmd_simulate.cpp
void register_modes_command(CLI::App& app);     // cmd_simulate.cpp
void register_mfcc_commands(CLI::App& app);     // cmd_mfcc.cpp: mfcc, di
void register_study_command(CLI::App& app);     // cmd_study.cpp
void register_analyze_command(CLI::App& app);   // cmd_analyze.cpp

void set_exit_code(int code);
int last_exit_code();

/// Runs a command body and turns what it throws into one message on stderr
/// and the exit code: InputError or std::invalid_argument (bad input, also
/// from a kernel's parameter checks) -> "driveby NAME: error: ..." and 2; any
/// other exception -> "driveby NAME: internal error: ..." and 1. The body
/// returns its exit code, or nothing for 0. A DRIVEBY_SIMD this process
/// cannot honour stops every command before it starts (exit 2).
template <class F>
void run_guarded(const char* name, F&& body) {
  try {
    simd::active();
    if constexpr (std::is_void_v<decltype(body())>) {
      body();
      set_exit_code(0);
    } else {
      set_exit_code(body());
    }
  } catch (const std::invalid_argument& e) {  // InputError is not one: caught below
    std::cerr << "driveby " << name << ": error: " << e.what() << "\n";
    set_exit_code(2);
  } catch (const InputError& e) {
    std::cerr << "driveby " << name << ": error: " << e.what() << "\n";
    set_exit_code(2);
  } catch (const std::exception& e) {
    std::cerr << "driveby " << name << ": internal error: " << e.what() << "\n";
    set_exit_code(1);
  } catch (...) {
    std::cerr << "driveby " << name << ": internal error: an exception that is not a std::exception\n";
    set_exit_code(1);
  }
}

}  // namespace driveby::app
