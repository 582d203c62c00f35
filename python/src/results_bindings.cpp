// driveby._driveby.load_samples: a study's samples, read by the reader
// `driveby analyze` uses (apps/study_results: study.json's layout, then
// montecarlo::read_samples with every row check), for load_study. CSV and
// HDF5 go through the same code and come out as the same columns: ids that
// do not apply (empty cells, samples.h5's fill value) as a mask, not as a
// number. What the reader leaves out (a cut last row, rows past
// rows_committed, an incomplete last sample) is said in `warnings`.
#include "apps/common/input_error.hpp"
#include "apps/analyze/study_results.hpp"
#include "montecarlo/results.hpp"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cstdint>
#include <optional>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

namespace py = pybind11;
namespace mc = driveby::montecarlo;

namespace {

struct Column {
  std::string name;
  std::variant<std::vector<std::uint64_t>, std::vector<std::int64_t>, std::vector<double>, std::vector<std::string>,
               std::vector<bool>>
      values;
  std::vector<bool> missing;  ///< OptCount only
  bool optional = false;
};

template <class T>
py::array_t<T> to_array(const std::vector<T>& v) {
  return py::array_t<T>(static_cast<py::ssize_t>(v.size()), v.data());
}

py::dict load_samples(const std::string& dir, const std::string& source) {
  std::vector<Column> columns;
  bool first = true;
  std::optional<driveby::app::StudyResults> s;
  {
    py::gil_scoped_release release;
    driveby::app::StudyReadOptions o;
    o.source = source;
    o.on_sample = [&](const mc::SampleView& v) {
      for (const mc::SampleRow& row : v.rows) {
        std::size_t k = 0;
        mc::for_each_cell(row, [&](const char* name, const auto& cell) {
          using T = std::decay_t<decltype(cell)>;
          if (first) {
            Column c;
            c.name = name;
            if constexpr (std::is_same_v<T, mc::cell::OptCount>) {
              c.values = std::vector<std::uint64_t>{};
              c.optional = true;
            } else if constexpr (std::is_same_v<T, mc::cell::Flag>) {
              c.values = std::vector<bool>{};
            } else {
              c.values = std::vector<T>{};
            }
            columns.push_back(std::move(c));
          }
          Column& c = columns[k++];
          if constexpr (std::is_same_v<T, mc::cell::OptCount>) {
            std::get<std::vector<std::uint64_t>>(c.values).push_back(cell.value_or(0));
            c.missing.push_back(!cell.has_value());
          } else if constexpr (std::is_same_v<T, mc::cell::Flag>) {
            std::get<std::vector<bool>>(c.values).push_back(cell);
          } else {
            std::get<std::vector<T>>(c.values).push_back(cell);
          }
        });
        first = false;
      }
    };
    s.emplace(driveby::app::read_study(dir, o));
  }
  // The columns the file has (the study's variants, random damage and
  // scores decide them, as they decide what the study writes).
  bool random = false;
  for (bool r : s->scenario_random) random |= r;
  auto written = [&](const std::string& n) {
    if (n == "feature" || n == "crossings") return s->labelled;
    if (n.rfind("damage_", 0) == 0) return random;
    if (n == "mahalanobis" || n == "pca" || n == "regressed" || n == "joint")
      return std::find(s->score_names.begin(), s->score_names.end(), n) != s->score_names.end();
    return true;
  };
  py::dict data;
  py::dict masks;
  py::list order;
  for (const Column& c : columns) {
    if (!written(c.name)) continue;
    order.append(c.name);
    std::visit(
        [&](const auto& v) {
          using V = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<V, std::vector<std::string>>) {
            data[py::str(c.name)] = py::cast(v);
          } else if constexpr (std::is_same_v<V, std::vector<bool>>) {
            std::vector<std::uint8_t> b(v.begin(), v.end());
            data[py::str(c.name)] = to_array(b).attr("astype")("bool");
          } else {
            data[py::str(c.name)] = to_array(v);
          }
        },
        c.values);
    if (c.optional) {
      std::vector<std::uint8_t> m(c.missing.begin(), c.missing.end());
      masks[py::str(c.name)] = to_array(m).attr("astype")("bool");
    }
  }
  py::dict d;
  d["columns"] = order;
  d["data"] = data;
  d["missing"] = masks;
  d["warnings"] = s->warnings;
  return d;
}

}  // namespace

void bind_results(py::module_& m) {
  m.def("load_samples", &load_samples, py::arg("dir"), py::arg("source"));
}
