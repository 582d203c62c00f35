// `driveby mfcc` and `driveby di`: MFCC features (paper Eq. 4-8) and the
// damage index (Eq. 9) of acceleration records stored as CSV columns.
// Conventions: docs/signal-processing.md.
#include "apps/cli/commands.hpp"
#include "apps/common/csv_table.hpp"
#include "apps/config/features_options.hpp"
#include "apps/common/input_error.hpp"
#include "apps/signal/signal_features.hpp"
#include "kernels/signal/feature_pipeline.hpp"

#include <cmath>
#include <cstdint>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace driveby::app {

namespace {

namespace sig = driveby::signal;

struct Options {
  std::string column;
  double fs = 0.0;
  std::size_t window = 0, hop = 0, start = 0, frames = 22, nfft = 0, filters = 50;
  double fmax = 60.0;
  std::string mel = "adapted";
  std::string dct = "paper";
  double noise = 0.0;
  std::uint64_t seed = 0;
  std::string out;
  // CLI11 options, to ask whether the user set them.
  CLI::Option *o_fs = nullptr, *o_window = nullptr, *o_hop = nullptr, *o_start = nullptr, *o_frames = nullptr,
              *o_nfft = nullptr, *o_noise = nullptr, *o_seed = nullptr, *o_out = nullptr;
};

void add_common_options(CLI::App* cmd, Options& o) {
  cmd->add_option("--column", o.column, "Name of the signal column")->required();
  o.o_fs = cmd->add_option("--fs", o.fs, "Sampling frequency, Hz (default: 1 / spacing of a 't' column)");
  o.o_window = cmd->add_option("--window", o.window, "Frame length, samples (default: see --frames)");
  o.o_hop = cmd->add_option("--hop", o.hop, "Samples between frame starts (default: window * 30/64)");
  o.o_start = cmd->add_option("--start", o.start, "First sample of frame 0 (0-based, default 0)");
  o.o_frames = cmd->add_option(
      "--frames", o.frames,
      "Number of frames. Without --window/--hop: 22 frames, window/hop = 64/30 (34/64 overlap), spread "
      "evenly over the record; with them: all frames that fit");
  o.o_nfft = cmd->add_option("--nfft", o.nfft,
                             "FFT length (default: smallest power of two >= max(2048, window) that puts a bin "
                             "in every filter)");
  cmd->add_option("--filters", o.filters, "N_f, points of the mel filter bank (N_f - 2 triangles), default 50");
  cmd->add_option("--fmax", o.fmax, "Highest filter-bank frequency, Hz (default 60, at most fs/2)");
  cmd->add_option("--mel", o.mel, "Mel scale: adapted (5 ln(1+f/5), Eq. 5, default) or standard (Eq. 4)");
  cmd->add_option("--dct", o.dct, "Cepstral transform: paper (Eq. 7, k = 1..N_f-2, default) or ortho (DCT-II, k = 0..N_f-3)");
  o.o_noise = cmd->add_option("--noise", o.noise, "Add e * std(a) * N(0,1) noise first (e.g. 0.05); needs --seed");
  o.o_seed = cmd->add_option("--seed", o.seed, "Seed of the measurement-noise stream");
  o.o_out = cmd->add_option("--out", o.out, "Output CSV (default: standard output)");
}

/// Command-line names for the pipeline's option checks.
[[noreturn]] void cli_fail(const std::string& key, const std::string& what) { fail_flag({key, what}); }

/// The pipeline's options from the command line, checked as far as they can
/// be without the record.
sig::FeatureOptions feature_options(const SignalFeatureArgs& o) {
  sig::FeatureOptions f;
  f.channel = o.column;
  f.noise = o.noise.value_or(0.0);
  const bool has_w = o.window.has_value(), has_h = o.hop.has_value();
  f.framing = has_w || has_h ? sig::FramingKind::explicit_ : sig::FramingKind::covering;
  if (o.frames && *o.frames < 1) throw InputError("--frames must be at least 1");
  // Explicit framing without --frames: all frames that fit.
  f.frames = f.framing == sig::FramingKind::explicit_ && !o.frames ? 0 : o.frames.value_or(22);
  if (has_w) f.window = *o.window;
  if (has_h) f.hop = *o.hop;
  f.start = o.start;
  f.mfcc.n_points = o.filters;
  f.mfcc.f_max = o.fmax;
  if (o.mel == "adapted") f.mfcc.mel = sig::MelScale::adapted;
  else if (o.mel == "standard") f.mfcc.mel = sig::MelScale::standard;
  else cli_fail("mel", "'" + o.mel + "': expected adapted or standard");
  if (o.dct == "paper") f.mfcc.dct = sig::DctType::paper;
  else if (o.dct == "ortho") f.mfcc.dct = sig::DctType::ortho;
  else cli_fail("dct", "'" + o.dct + "': expected paper or ortho");
  if (o.nfft) {
    // 0 would mean "automatic" to the pipeline; on the command line that is
    // leaving --nfft out.
    if (*o.nfft == 0) cli_fail("nfft", "0 is shorter than any window (leave --nfft out for the automatic length)");
    f.mfcc.n_fft = *o.nfft;
  }
  if (Problem p; !f.IsValid(&p)) fail_flag(p);
  if (o.noise && !o.seed)
    throw InputError("--noise needs --seed S (the noise is a pure function of the seed, so runs are reproducible)");
  return f;
}

random::StreamId noise_stream(const SignalFeatureArgs& o, std::uint32_t substream) {
  return random::StreamId{o.seed.value_or(0), random::Purpose::measurement_noise, 0, 0, substream};
}

SignalRecord load_record(const std::string& file, const SignalFeatureArgs& o) {
  const CsvTable table = CsvTable::read(file);
  SignalRecord r;
  r.file = file;
  r.a = table.column(o.column);
  check_signal_samples(r.a, [&](std::size_t i) {
    return file + ": line " + std::to_string(table.line_of_row(i)) + ", column '" + o.column + "'";
  });
  const bool has_t = table.has("t");
  if (has_t && !table.column("t").empty()) r.t_first = table.column("t").front();
  if (o.fs) {
    if (!(*o.fs > 0.0) || !std::isfinite(*o.fs)) throw InputError("--fs " + option_number(*o.fs) + ": must be positive");
    r.fs = *o.fs;
    return r;
  }
  if (!has_t)
    throw InputError(file + ": no 't' column to take the sampling frequency from; pass --fs HZ");
  const auto& t = table.column("t");
  if (t.size() < 2) throw InputError(file + ": column 't' needs at least 2 rows to give a sampling frequency");
  const double dt = (t.back() - t.front()) / static_cast<double>(t.size() - 1);
  if (!(dt > 0.0)) throw InputError(file + ": column 't' does not increase; pass --fs HZ");
  for (std::size_t i = 1; i < t.size(); ++i) {
    const double step = t[i] - t[i - 1];
    if (std::abs(step - dt) > 1e-3 * dt)
      throw InputError(file + ": line " + std::to_string(table.line_of_row(i)) + ", column 't': time step " +
                       option_number(step) + " s differs from the mean step " + option_number(dt) +
                       " s; the samples must be uniformly spaced (or pass --fs HZ)");
  }
  r.fs = 1.0 / dt;
  return r;
}

sig::Framing make_framing(std::size_t n, const sig::FeatureOptions& f, const std::string& what) {
  if (f.start >= n)
    throw InputError("--start " + std::to_string(f.start) + " is past the last sample of " + what + " (" +
                     std::to_string(n) + " samples)");
  if (f.framing == sig::FramingKind::covering) {
    const std::size_t avail = n - f.start;
    const std::size_t F = f.frames;
    // Even cover: window = (64/30) hop and (F-1) hop + window <= avail.
    const double h = std::floor(static_cast<double>(avail) / (static_cast<double>(F - 1) + sig::kPaperWindowOverHop));
    if (F > 1 && (h < 1.0 || std::llround(h * sig::kPaperWindowOverHop) < 2))
      throw InputError(what + " has " + std::to_string(n) + " samples, fewer than " + std::to_string(F) +
                       " frames of at least 2 samples need; lower --frames or give --window");
    if (avail < 2) throw InputError(what + " has fewer samples than one window of 2 samples");
    return sig::covering_framing(avail, F, sig::kPaperWindowOverHop, f.start);
  }
  return make_explicit_framing(n, f, what, cli_fail);
}

/// The pipeline for records at fs framed with `window`-sample frames.
sig::FeaturePipeline make_pipeline(const sig::FeatureOptions& f, double fs, std::size_t window, const std::string& file) {
  std::optional<sig::FeaturePipeline> p;
  if (Problem problem; !f.IsValidFor(fs, window, file, &problem)) fail_flag(problem);
  with_option_names(cli_fail, [&] { p.emplace(fs, f); });
  return std::move(*p);
}

void emit(const Options& o, const std::string& text) {
  if (o.o_out->count() > 0 && !o.out.empty()) {
    write_text_atomically(o.out, text);
  } else {
    std::cout << text;
    std::cout.flush();
    if (!std::cout) throw InputError("cannot write to standard output");
  }
}

std::vector<std::string> warnings_of(const sig::MfccExtractor& ex, std::size_t floored, const std::string& what) {
  std::vector<std::string> w = ex.warnings();
  if (floored > 0 && w.empty())
    w.push_back(what + ": " + std::to_string(floored) + " filter energies were zero and floored (silent frames?)");
  return w;
}

void report(const std::vector<std::string>& warnings) {
  for (const auto& w : warnings) std::cerr << "driveby: warning: " << w << '\n';
}

/// The flags the user gave, as the shared options.
SignalFeatureArgs args_of(const Options& o) {
  SignalFeatureArgs a;
  a.column = o.column;
  if (o.o_fs->count() > 0) a.fs = o.fs;
  if (o.o_window->count() > 0) a.window = o.window;
  if (o.o_hop->count() > 0) a.hop = o.hop;
  if (o.o_frames->count() > 0) a.frames = o.frames;
  if (o.o_nfft->count() > 0) a.nfft = o.nfft;
  a.start = o.start;
  a.filters = o.filters;
  a.fmax = o.fmax;
  a.mel = o.mel;
  a.dct = o.dct;
  if (o.o_noise->count() > 0) a.noise = o.noise;
  if (o.o_seed->count() > 0) a.seed = o.seed;
  return a;
}

void run_mfcc(const std::string& file, const Options& o) {
  const SignalFeatureArgs args = args_of(o);
  feature_options(args);  // the options are refused before the file is read
  const SignalRecord r = load_record(file, args);
  const SignalMfcc m = signal_mfcc(r, args);
  report(m.warnings);

  std::vector<std::string> names{"frame", "t_center"};
  for (auto& n : m.names) names.push_back(n);
  CsvWriter w(names);
  std::vector<double> row(names.size());
  const Eigen::MatrixXd& c = m.coefficients;
  for (std::size_t j = 0; j < m.framing.count; ++j) {
    row[0] = static_cast<double>(j);
    row[1] = m.framing.center_time(j, r.fs, r.t_first);
    for (Eigen::Index k = 0; k < c.cols(); ++k) row[2 + static_cast<std::size_t>(k)] = c(static_cast<Eigen::Index>(j), k);
    w.add_row(row);
  }
  emit(o, w.text());
}

void run_di(const std::string& healthy_file, const std::string& damaged_file, const Options& o) {
  const SignalFeatureArgs args = args_of(o);
  feature_options(args);
  const SignalRecord u = load_record(healthy_file, args);
  const SignalRecord d = load_record(damaged_file, args);
  const SignalDi r = signal_di(u, d, args);
  report(r.warnings);

  CsvWriter w({"frame", "t_center", "position", "di"});
  for (std::size_t j = 0; j < r.framing.count; ++j) {
    const double row[4] = {static_cast<double>(j), r.framing.center_time(j, u.fs, u.t_first),
                           std::numeric_limits<double>::quiet_NaN(), r.di[static_cast<Eigen::Index>(j)]};
    w.add_row(row);
  }
  emit(o, w.text());
}

}  // namespace

void check_signal_samples(const std::vector<double>& a, const std::function<std::string(std::size_t)>& where) {
  // Beyond this bound squared samples overflow inside the FFT (NaN features).
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!(std::abs(a[i]) <= sig::kMaxAbsSample))
      throw InputError(where(i) + ": " + option_number(a[i]) + " is beyond the largest magnitude a signal may have (|x| <= " +
                       option_number(sig::kMaxAbsSample) + ")");
}

SignalMfcc signal_mfcc(const SignalRecord& r, const SignalFeatureArgs& args) {
  const sig::FeatureOptions f = feature_options(args);
  const std::string what = r.file + " (column '" + args.column + "')";
  SignalMfcc m;
  m.framing = make_framing(r.a.size(), f, what);
  const sig::FeaturePipeline pipeline = make_pipeline(f, r.fs, m.framing.window, r.file);
  sig::FeatureWorkspace ws;
  pipeline.compute(r.a, m.framing, noise_stream(args, 0), ws, m.coefficients);
  const sig::MfccExtractor& ex = pipeline.extractor(m.framing.window);
  m.warnings = warnings_of(ex, ws.floored_count(), r.file);
  m.names = sig::coefficient_names(ex);
  return m;
}

SignalDi signal_di(const SignalRecord& u, const SignalRecord& d, const SignalFeatureArgs& args) {
  const sig::FeatureOptions f = feature_options(args);
  if (std::abs(u.fs - d.fs) > 1e-9 * u.fs)
    throw InputError(d.file + ": sampling frequency " + option_number(d.fs) + " Hz differs from " + option_number(u.fs) +
                     " Hz of " + u.file);
  // Frame the common length (the shorter record) so both see the same frames.
  const bool u_short = u.a.size() <= d.a.size();
  const std::string what = (u_short ? u.file : d.file) + " (column '" + args.column + "')";
  const std::size_t n = std::min(u.a.size(), d.a.size());
  SignalDi r;
  r.framing = make_framing(n, f, what);
  const sig::FeaturePipeline pipeline = make_pipeline(f, u.fs, r.framing.window, u.file);
  sig::FeatureWorkspace ws;
  Eigen::MatrixXd cu, cd;
  pipeline.compute(u.a, r.framing, noise_stream(args, 0), ws, cu);
  pipeline.compute(d.a, r.framing, noise_stream(args, 1), ws, cd);
  r.warnings = warnings_of(pipeline.extractor(r.framing.window), ws.floored_count(), u.file + " / " + d.file);
  r.di = sig::FeaturePipeline::damage_index(cu, cd);
  return r;
}

void register_mfcc_commands(CLI::App& app) {
  {
    auto o = std::make_shared<Options>();
    auto file = std::make_shared<std::string>();
    auto* cmd = app.add_subcommand(
        "mfcc", "MFCC features of one signal column: CSV frame,t_center,k1..kK (docs/signal-processing.md)");
    cmd->add_option("signal", *file, "Signal CSV (header row of names; numeric rows)")->required();
    add_common_options(cmd, *o);
    cmd->callback([o, file] { run_guarded("mfcc", [&] { run_mfcc(*file, *o); }); });
  }
  {
    auto o = std::make_shared<Options>();
    auto healthy = std::make_shared<std::string>();
    auto damaged = std::make_shared<std::string>();
    auto* cmd = app.add_subcommand(
        "di", "Damage index (Eq. 9) per frame between a healthy and a test record: CSV frame,t_center,position,di");
    cmd->add_option("healthy", *healthy, "Healthy reference CSV")->required();
    cmd->add_option("damaged", *damaged, "Test (possibly damaged) CSV")->required();
    add_common_options(cmd, *o);
    cmd->callback([o, healthy, damaged] { run_guarded("di", [&] { run_di(*healthy, *damaged, *o); }); });
  }
}

}  // namespace driveby::app
