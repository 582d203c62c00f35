// driveby._driveby: the compiled half of the Python module (docs/python.md).
// Every function here calls the code the command line runs (apps/); the
// argument checks that are Python's business (types, shapes, NaN) live in
// python/driveby/__init__.py, which is the public face.
#include "apps/common/input_error.hpp"
#include "apps/signal/signal_features.hpp"
#include "apps/config/simulation_config.hpp"
#include "apps/simulate/simulation_run.hpp"
#include "apps/analyze/study_analysis.hpp"
#include "apps/study/study_run.hpp"
#include "apps/config/toml_reader.hpp"
#include "kernels/simd/instruction_set.hpp"

#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace py = pybind11;
namespace app = driveby::app;

void bind_stats(py::module_& m);    // stats_bindings.cpp
void bind_results(py::module_& m);  // results_bindings.cpp

namespace {

// ------------------------------------------------------------ dict -> TOML
// The dict is turned into the toml11 document the file parser would have
// produced, so it goes through the same strict reader: unknown keys, types
// and ranges are refused with the same messages (naming "<dict>").

std::string type_name(const py::handle& v) { return py::str(py::type::handle_of(v).attr("__name__")); }

[[noreturn]] void type_fail(const std::string& key, const std::string& what) {
  throw py::type_error("config key '" + key + "': " + what);
}

toml::value to_toml(const py::handle& v, const std::string& key);

/// The dicts and lists being converted, outermost first: a container that
/// holds itself, or one nested past what a TOML file may nest, would recurse
/// until the stack overflows.
class ContainerPath {
 public:
  ContainerPath(const py::handle& v, const std::string& key) {
    for (PyObject* p : open_)
      if (p == v.ptr()) throw py::value_error("config key '" + app::shown_key(key) + "': the " + type_name(v) +
                                              " contains itself (a configuration is a tree of dicts and lists)");
    if (open_.size() >= app::kMaxConfigNesting)
      throw py::value_error("config key '" + app::shown_key(key) + "': dicts and lists nest deeper than " +
                            std::to_string(app::kMaxConfigNesting) + " levels, the most a configuration may nest " +
                            "(docs/limits.md)");
    open_.push_back(v.ptr());
  }
  ContainerPath(const ContainerPath&) = delete;
  ContainerPath& operator=(const ContainerPath&) = delete;
  ~ContainerPath() { open_.pop_back(); }

 private:
  static thread_local std::vector<PyObject*> open_;
};
thread_local std::vector<PyObject*> ContainerPath::open_;

toml::table to_table(const py::handle& mapping, const std::string& key) {
  const ContainerPath guard(mapping, key.empty() ? "<dict>" : key);
  toml::table t;
  for (const auto& item : py::reinterpret_borrow<py::dict>(mapping)) {
    if (!py::isinstance<py::str>(item.first))
      type_fail(key.empty() ? type_name(item.first) : key,
                "keys must be strings (got " + type_name(item.first) + ")");
    const std::string name = py::cast<std::string>(item.first);
    const std::string dotted = key.empty() ? name : key + "." + name;
    t.emplace(name, to_toml(item.second, dotted));
  }
  return t;
}

toml::value to_toml(const py::handle& v, const std::string& key) {
  // numpy arrays and scalars (float32, int64, 0-d arrays) as the Python
  // values they hold: a 0-d array would otherwise pass for an integer index.
  if (py::isinstance<py::array>(v) || py::isinstance(v, py::module_::import("numpy").attr("generic")))
    return to_toml(v.attr("tolist")(), key);
  if (py::isinstance<py::bool_>(v)) return toml::value(py::cast<bool>(v));
  if (PyFloat_Check(v.ptr())) return toml::value(py::cast<double>(v));
  if (py::isinstance<py::int_>(v) || (PyIndex_Check(v.ptr()) && !py::isinstance<py::str>(v))) {
    int overflow = 0;
    const py::object i = py::reinterpret_steal<py::object>(PyNumber_Index(v.ptr()));
    if (!i) throw py::error_already_set();
    const long long x = PyLong_AsLongLongAndOverflow(i.ptr(), &overflow);
    if (overflow != 0) throw py::value_error("config key '" + key + "': the integer does not fit in 64 bits");
    return toml::value(static_cast<toml::integer>(x));
  }
  if (py::isinstance<py::str>(v)) return toml::value(py::cast<std::string>(v));
  if (py::isinstance<py::dict>(v)) return toml::value(to_table(v, key));
  if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
    const ContainerPath guard(v, key);
    toml::array a;
    std::size_t i = 0;
    for (const auto& e : v) a.push_back(to_toml(e, key + "[" + std::to_string(++i) + "]"));
    return toml::value(std::move(a));
  }
  type_fail(key, "a TOML value is a bool, int, float, str, list or dict (got " + type_name(v) + ")");
}

app::SimulationConfig load_config(const py::object& config) {
  if (py::isinstance<py::dict>(config)) {
    auto doc = std::make_shared<const toml::value>(to_table(config, ""));
    return app::load_simulation_config(doc, "<dict>", std::filesystem::current_path());
  }
  if (py::isinstance<py::str>(config) || py::hasattr(config, "__fspath__")) {
    const py::object path = py::module_::import("os").attr("fspath")(config);
    return app::load_simulation_config(std::filesystem::path(py::cast<std::string>(path)));
  }
  throw py::type_error("config must be a path (str or os.PathLike) or a dict with the TOML file's structure (got " +
                       type_name(config) + ")");
}

py::object json_to_python(const nlohmann::json& j) {
  return py::module_::import("json").attr("loads")(j.dump());
}

py::array_t<double> column_array(const std::vector<double>& data, std::size_t columns, std::size_t col) {
  const std::size_t rows = columns == 0 ? 0 : data.size() / columns;
  py::array_t<double> a(static_cast<py::ssize_t>(rows));
  auto w = a.mutable_unchecked<1>();
  for (std::size_t r = 0; r < rows; ++r) w(static_cast<py::ssize_t>(r)) = data[r * columns + col];
  return a;
}

py::array_t<double> matrix_array(const Eigen::MatrixXd& m) {
  py::array_t<double> a({static_cast<py::ssize_t>(m.rows()), static_cast<py::ssize_t>(m.cols())});
  auto w = a.mutable_unchecked<2>();
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index k = 0; k < m.cols(); ++k) w(i, k) = m(i, k);
  return a;
}

py::array_t<double> vector_array(const std::vector<double>& v) { return py::array_t<double>(v.size(), v.data()); }

// ------------------------------------------------------------ simulate, modes

py::dict simulate(const py::object& config) {
  driveby::simd::active();
  const app::SimulationConfig c = load_config(config);
  std::optional<app::PreparedSimulation> prepared;
  std::optional<app::SimulationOutput> out;
  {
    py::gil_scoped_release release;
    prepared.emplace(app::prepare_simulation(c));
    out.emplace(app::run_simulation(c, *prepared, {}));
  }
  const auto& rec = out->result.record;
  py::dict response;  // insertion order: response.csv's columns
  for (std::size_t k = 0; k < rec.columns(); ++k) response[py::str(rec.names[k])] = column_array(rec.data, rec.columns(), k);
  py::dict r;
  r["response"] = response;
  r["config"] = json_to_python(c.resolved);
  r["run"] = json_to_python(out->run);
  r["warnings"] = prepared->warnings;
  if (out->features) {
    const auto& plan = *prepared->plan;
    py::dict f;
    f["mfcc"] = matrix_array(out->features->coefficients);
    f["names"] = plan.coefficient_names;
    f["t_center"] = vector_array(plan.t_center);
    f["position"] = vector_array(plan.position);
    if (plan.has_reference) f["di"] = vector_array(std::vector<double>(out->features->di.data(), out->features->di.data() + out->features->di.size()));
    r["features"] = f;
  }
  return r;
}

py::list modes(const py::object& config, int count) {
  driveby::simd::active();
  const app::SimulationConfig c = load_config(config);
  std::vector<driveby::vtbi::Mode> m;
  {
    py::gil_scoped_release release;
    m = app::simulation_modes(c, count);
  }
  py::list rows;
  for (const auto& x : m) rows.append(py::make_tuple(x.subsystem, x.index, x.frequency_hz, x.description));
  return rows;
}

// ------------------------------------------------------------ mfcc, di

app::SignalFeatureArgs feature_args(const py::dict& o) {
  app::SignalFeatureArgs a;
  auto get = [&](const char* k) -> std::optional<py::object> {
    if (!o.contains(k) || o[k].is_none()) return std::nullopt;
    return py::reinterpret_borrow<py::object>(o[k]);
  };
  if (auto v = get("window")) a.window = py::cast<std::size_t>(*v);
  if (auto v = get("hop")) a.hop = py::cast<std::size_t>(*v);
  if (auto v = get("frames")) a.frames = py::cast<std::size_t>(*v);
  if (auto v = get("nfft")) a.nfft = py::cast<std::size_t>(*v);
  if (auto v = get("start")) a.start = py::cast<std::size_t>(*v);
  if (auto v = get("filters")) a.filters = py::cast<std::size_t>(*v);
  if (auto v = get("fmax")) a.fmax = py::cast<double>(*v);
  if (auto v = get("mel")) a.mel = py::cast<std::string>(*v);
  if (auto v = get("dct")) a.dct = py::cast<std::string>(*v);
  if (auto v = get("noise")) a.noise = py::cast<double>(*v);
  if (auto v = get("seed")) a.seed = py::cast<std::uint64_t>(*v);
  if (auto v = get("name")) a.column = py::cast<std::string>(*v);
  return a;
}

app::SignalRecord record_of(const std::string& name, const py::array_t<double, py::array::c_style>& a, double fs,
                            double t0) {
  app::SignalRecord r;
  r.file = name;
  r.a.assign(a.data(), a.data() + a.size());
  r.fs = fs;
  r.t_first = t0;
  app::check_signal_samples(r.a, [&](std::size_t i) { return name + "[" + std::to_string(i) + "]"; });
  return r;
}

py::dict framing_dict(const driveby::signal::Framing& f, double fs, double t0) {
  std::vector<double> t(f.count);
  std::vector<double> first(f.count);
  for (std::size_t j = 0; j < f.count; ++j) {
    t[j] = f.center_time(j, fs, t0);
    first[j] = static_cast<double>(f.first_sample(j));
  }
  py::dict d;
  d["start"] = f.start;
  d["window"] = f.window;
  d["hop"] = f.hop;
  d["count"] = f.count;
  d["first_sample"] = py::array_t<double>(first.size(), first.data()).attr("astype")("int64");
  d["t_center"] = vector_array(t);
  return d;
}

py::tuple mfcc(const py::array_t<double, py::array::c_style>& signal, double fs, double t0, const py::dict& options) {
  driveby::simd::active();
  app::SignalFeatureArgs args = feature_args(options);
  const app::SignalRecord r = record_of(args.column, signal, fs, t0);
  std::optional<app::SignalMfcc> m;
  {
    py::gil_scoped_release release;
    m.emplace(app::signal_mfcc(r, args));
  }
  return py::make_tuple(matrix_array(m->coefficients), framing_dict(m->framing, fs, t0), m->names, m->warnings);
}

py::tuple di(const py::array_t<double, py::array::c_style>& u, const py::array_t<double, py::array::c_style>& d,
             double fs, double t0, const py::dict& options) {
  driveby::simd::active();
  app::SignalFeatureArgs args = feature_args(options);
  const app::SignalRecord ru = record_of("u", u, fs, t0), rd = record_of("d", d, fs, t0);
  std::optional<app::SignalDi> r;
  {
    py::gil_scoped_release release;
    r.emplace(app::signal_di(ru, rd, args));
  }
  return py::make_tuple(vector_array(std::vector<double>(r->di.data(), r->di.data() + r->di.size())),
                        framing_dict(r->framing, fs, t0), r->warnings);
}

// ------------------------------------------------------------ study

// The study runs on a thread of its own; this (the caller's) thread wakes
// at least every `interval` s and calls `progress` with the latest commit's
// counts, so a notebook's bar moves between the engine's commits (which
// come every chunk of samples) and the callback always runs on the thread
// that called run_study. An exception it raises ends the calls and is
// raised once the study has stopped.
py::dict run_study(const py::object& config, const std::string& out, int threads, std::size_t lanes, bool resume,
                   bool quiet, const py::object& progress, const std::string& device, const std::string& format,
                   double interval) {
  driveby::simd::active();
  app::StudyRunRequest r;
  if (py::isinstance<py::dict>(config)) {
    r.config = "<dict>";
    r.document = std::make_shared<const toml::value>(to_table(config, ""));
  } else {
    r.config = py::cast<std::string>(config);
  }
  r.out = out;
  r.threads = threads;
  r.lanes = lanes;
  r.resume = resume;
  r.quiet = quiet;
  r.device = device;
  r.format = format;
  struct Shared {
    std::mutex m;
    std::condition_variable cv;
    driveby::montecarlo::Progress last;
    bool started = false, finished = false;
  } sh;
  if (!progress.is_none()) {
    r.progress = [&sh](const driveby::montecarlo::Progress& p) {
      {
        const std::lock_guard<std::mutex> lock(sh.m);
        sh.last = p;
        sh.started = true;
      }
      sh.cv.notify_one();
    };
  }
  app::StudyRunOutcome o;
  std::exception_ptr failure;
  std::optional<py::error_already_set> error;
  auto call = [&](const driveby::montecarlo::Progress& p, double elapsed, bool final_call) {
    if (error) return;
    try {
      py::dict d;
      d["done"] = p.done;
      d["total"] = p.total;
      d["done_this_run"] = p.done_this_run;
      d["crossings"] = p.crossings;
      d["elapsed"] = elapsed;
      // Rates over the engine's time to the last commit (the counts' own
      // clock); None until a commit has come in.
      const double busy = final_call ? elapsed : p.elapsed;
      if (busy > 0 && p.done_this_run > 0) {
        d["crossings_per_second"] = double(p.crossings) / busy;
        const double per_sample = busy / double(p.done_this_run);
        d["eta"] = std::max(0.0, double(p.total - p.done) * per_sample - (elapsed - busy));
      } else {
        d["crossings_per_second"] = py::none();
        d["eta"] = py::none();
      }
      d["final"] = final_call;
      progress(d);
    } catch (py::error_already_set& e) {
      error.emplace(std::move(e));
    }
  };
  {
    py::gil_scoped_release release;
    const auto t0 = std::chrono::steady_clock::now();
    std::thread worker([&] {
      try {
        o = app::run_study_directory(r);
      } catch (...) {
        failure = std::current_exception();
      }
      {
        const std::lock_guard<std::mutex> lock(sh.m);
        sh.finished = true;
      }
      sh.cv.notify_one();
    });
    if (!progress.is_none()) {
      // The first call as soon as the study has started, then one every
      // `interval` s whether or not a commit came in between.
      std::unique_lock<std::mutex> lock(sh.m);
      bool reported = false;
      auto next = std::chrono::steady_clock::now();
      for (;;) {
        sh.cv.wait_until(lock, next, [&] { return sh.finished || (sh.started && !reported); });
        if (sh.finished) break;
        next = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                       std::chrono::duration<double>(interval));
        if (!sh.started) continue;  // still reading the study: nothing to report yet
        reported = true;
        const driveby::montecarlo::Progress p = sh.last;
        lock.unlock();
        {
          py::gil_scoped_acquire acquire;
          call(p, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), false);
        }
        lock.lock();
      }
    }
    worker.join();
    if (!failure && !progress.is_none() && sh.started) {
      py::gil_scoped_acquire acquire;
      driveby::montecarlo::Progress p = sh.last;
      p.done = o.summary.next;
      p.done_this_run = o.summary.committed;
      p.crossings = o.summary.crossings;
      call(p, o.summary.wall_seconds, true);
    }
  }
  if (failure) std::rethrow_exception(failure);
  if (error) throw std::move(*error);
  py::dict d;
  d["exit_code"] = o.exit_code;
  d["complete"] = o.complete;
  d["committed"] = o.summary.committed;
  d["next"] = o.summary.next;
  d["total"] = o.summary.total;
  d["crossings"] = o.summary.crossings;
  d["failures"] = o.summary.failures;
  d["wall_seconds"] = o.summary.wall_seconds;
  return d;
}

py::tuple analyze(const py::dict& options) {
  app::AnalyzeRequest a;
  a.dir = py::cast<std::string>(options["dir"]);
  if (options.contains("out") && !options["out"].is_none()) a.out = py::cast<std::string>(options["out"]);
  if (options.contains("summary")) a.summary = py::cast<std::string>(options["summary"]);
  if (options.contains("score")) a.score = py::cast<std::string>(options["score"]);
  if (options.contains("far")) a.far = py::cast<double>(options["far"]);
  if (options.contains("confidence")) a.confidence = py::cast<double>(options["confidence"]);
  if (options.contains("pod")) a.pod = py::cast<double>(options["pod"]);
  if (options.contains("pod_link")) a.pod_link = py::cast<std::string>(options["pod_link"]);
  if (options.contains("tolerance") && !options["tolerance"].is_none())
    a.tolerance = py::cast<double>(options["tolerance"]);
  if (options.contains("bootstrap")) a.bootstrap = py::cast<std::size_t>(options["bootstrap"]);
  a.no_figures = true;
  std::optional<app::AnalyzeOutcome> o;
  {
    py::gil_scoped_release release;
    o.emplace(app::analyze_study(a));
    app::write_analysis(*o);  // the command's folder (analysis_folder), lock and all-or-nothing write
  }
  py::list files;
  for (const auto& [name, text] : o->files)
    if (name != "report.json") files.append(py::make_tuple(name, py::bytes(text)));
  return py::make_tuple(files, json_to_python(o->report), o->summary, o->out.string());
}

}  // namespace

PYBIND11_MODULE(_driveby, m) {
  m.doc() = "driveby's engine (the same code as the driveby command line); use the package driveby";
  // Bad input, as the command line reports it (exit code 2): ValueError.
  static py::exception<app::InputError> input_error(m, "InputError", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const app::InputError& e) {
      PyErr_SetString(input_error.ptr(), e.what());
    } catch (const std::invalid_argument& e) {
      PyErr_SetString(input_error.ptr(), e.what());
    }
  });
  m.attr("version") = DRIVEBY_VERSION;
  m.attr("max_abs_sample") = driveby::signal::kMaxAbsSample;
  m.def("simulate", &simulate, py::arg("config"));
  m.def("modes", &modes, py::arg("config"), py::arg("count"));
  m.def("mfcc", &mfcc, py::arg("signal"), py::arg("fs"), py::arg("t0"), py::arg("options"));
  m.def("di", &di, py::arg("u"), py::arg("d"), py::arg("fs"), py::arg("t0"), py::arg("options"));
  m.def("run_study", &run_study, py::arg("config"), py::arg("out"), py::arg("threads"), py::arg("lanes"),
        py::arg("resume"), py::arg("quiet"), py::arg("progress"), py::arg("device"), py::arg("format"),
        py::arg("interval"));
  m.def("analyze", &analyze, py::arg("options"));
  bind_stats(m);
  bind_results(m);
  m.def("instruction_set", [] { return std::string(driveby::simd::name(driveby::simd::active())); });
}
