#include "montecarlo/samples_hdf5_grid.hpp"

#include "montecarlo/samples_hdf5.hpp"

#include <hdf5_hl.h>  // H5DS: dimension scales

#include <algorithm>
#include <cmath>
#include <limits>

namespace driveby::montecarlo::detail {

using namespace hdf5;

const std::vector<std::pair<const char*, Kind>>& Conditions::specs() {
  static const std::vector<std::pair<const char*, Kind>> s{
      {"scenario", Kind::count},  {"speed_kmh", Kind::real}, {"payload", Kind::real},
      {"ei_factor", Kind::real},  {"damage", Kind::text},    {"damage_severity", Kind::real},
      {"damage_position", Kind::real}};
  return s;
}

std::string Conditions::names() {
  std::string out;
  for (const auto& [name, kind] : specs()) out += std::string(out.empty() ? "" : " ") + name;
  return out;
}

void Conditions::create(hid_t group, hid_t scale, hsize_t chunk, const std::string& file) {
  init();
  for (Column& c : columns_) {
    c.dset = create_series(group, c, chunk, samples_unit(c.name), file);
    attach_scale(c.dset.get(), scale, 0, c.name, file);
  }
}

bool Conditions::open(hid_t group, const std::string& file) {
  init();
  for (const Column& c : columns_)
    if (H5Lexists(group, c.name.c_str(), H5P_DEFAULT) <= 0) {
      columns_.clear();
      return false;
    }
  for (Column& c : columns_)
    c.dset = Handle(ok(H5Dopen2(group, c.name.c_str(), H5P_DEFAULT), file, "open " + c.name), H5Dclose);
  return true;
}

void Conditions::push(const Study& study, std::uint64_t scenario_id, const CrossingDraw& d) {
  if (!enabled()) return;
  cell::Text regions;
  cell::OptCount count;
  double severity = 0.0, position = 0.0, length = 0.0;
  set_damage(crossing_damage(study, d), regions, count, severity, position, length);
  std::get<std::vector<std::uint64_t>>(columns_[0].values).push_back(scenario_id);
  std::get<std::vector<double>>(columns_[1].values).push_back(d.speed_kmh);
  std::get<std::vector<double>>(columns_[2].values).push_back(d.payload);
  std::get<std::vector<double>>(columns_[3].values).push_back(d.ei_factor);
  std::get<std::vector<std::string>>(columns_[4].values)
      .push_back(study.damage[scenario(study, scenario_id).damage].name);
  std::get<std::vector<double>>(columns_[5].values).push_back(severity);
  std::get<std::vector<double>>(columns_[6].values).push_back(position);
}

void Conditions::write(hsize_t at, std::size_t n, const std::string& file) {
  for (Column& c : columns_) append_column(c, at, n, file);
}

void Conditions::truncate(hsize_t n, const std::string& file) {
  for (Column& c : columns_) ok(H5Dset_extent(c.dset.get(), &n), file, "truncate " + c.name, 0);
}

void Conditions::init() {
  columns_.clear();
  for (const auto& [name, kind] : specs()) {
    Column c;
    c.name = name;
    c.kind = kind;
    reset_values(c);
    columns_.push_back(std::move(c));
  }
}

SampleGrid::SampleGrid(const Study& study, std::string file, std::size_t chunk_rows)
    : study_(study), file_(std::move(file)), frames_(study.features.frames) {
  for (const FeatureVariant& v : feature_variants(study))
    for (std::uint64_t n : study.assessment.crossings) {
      feature_.push_back(v.name);
      crossings_.push_back(n);
    }
  arrays_.push_back("di");
  for (ScoreKind k : study.scores.kinds) arrays_.push_back(to_string(k));
  // About chunk_rows values per chunk, as a /samples column's.
  chunk_ = std::max<std::size_t>(1, chunk_rows / std::max<std::size_t>(1, assessments() * frames_));
  buffer_.resize(arrays_.size());
}

void SampleGrid::create(hid_t root) {
  const hsize_t chunk = chunk_;
  sample_ = growing_scale(root, "sample", chunk, file_);
  write_string_attribute(sample_.get(), "long_name", "global sample index: scenario x samples + sample", file_);
  const Handle frame = index_scale(root, "frame", frames_, file_);
  Handle assessment = fixed_strings(root, "assessment", labels());
  ok(H5DSset_scale(assessment.get(), "assessment"), file_, "dimension scale assessment", 0);
  {
    Handle f = fixed_strings(root, "feature", feature_);
    attach_scale(f.get(), assessment.get(), 0, "feature", file_);
    Handle n = fixed_dataset(root, "crossings", H5T_STD_U64LE, assessments());
    write_all(n.get(), H5T_NATIVE_UINT64, crossings_.data(), "crossings");
    attach_scale(n.get(), assessment.get(), 0, "crossings", file_);
  }
  {
    const hsize_t dims = frames_;
    Handle space(H5Screate_simple(1, &dims, nullptr), H5Sclose);
    Handle dcpl(ok(H5Pcreate(H5P_DATASET_CREATE), file_, "dataset properties"), H5Pclose);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    ok(H5Pset_fill_value(dcpl.get(), H5T_NATIVE_DOUBLE, &nan), file_, "fill value", 0);
    position_ = Handle(ok(H5Dcreate2(root, "position", H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, dcpl.get(),
                                     H5P_DEFAULT),
                          file_, "create position"),
                       H5Dclose);
    write_string_attribute(position_.get(), "units", "m", file_);
    write_string_attribute(position_.get(), "long_name", "frame centre on the bridge, from the left support", file_);
    attach_scale(position_.get(), frame.get(), 0, "position", file_);
  }
  conditions_.create(root, sample_.get(), chunk, file_);
  const std::string coordinates = Conditions::names() + " position feature crossings";
  for (std::size_t a = 0; a < arrays_.size(); ++a) {
    Handle d = grid_dataset(root, arrays_[a].c_str(), 3, H5T_IEEE_F64LE);
    attach_scale(d.get(), sample_.get(), 0, arrays_[a], file_);
    attach_scale(d.get(), assessment.get(), 1, arrays_[a], file_);
    attach_scale(d.get(), frame.get(), 2, arrays_[a], file_);
    write_string_attribute(d.get(), "coordinates", coordinates + " ok", file_);
    arrays_dset_.push_back(std::move(d));
  }
  ok_ = grid_dataset(root, "ok", 2, H5T_STD_U8LE);
  attach_scale(ok_.get(), sample_.get(), 0, "ok", file_);
  attach_scale(ok_.get(), assessment.get(), 1, "ok", file_);
}

bool SampleGrid::open(hid_t root) {
  if (H5Lexists(root, "di", H5P_DEFAULT) <= 0) return false;
  sample_ = open_dataset(root, "sample", file_);
  position_ = open_dataset(root, "position", file_);
  ok_ = open_dataset(root, "ok", file_);
  for (const std::string& a : arrays_) arrays_dset_.push_back(open_dataset(root, a.c_str(), file_));
  if (!conditions_.open(root, file_)) throw ResultsError(file_ + ": /di without /speed_kmh (damaged file?)");
  std::vector<double> p(frames_);
  ok(H5Dread(position_.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data()), file_, "read position",
     0);
  have_position_ = frames_ == 0 || !std::isnan(p[0]);
  return true;
}

void SampleGrid::truncate(std::uint64_t samples) {
  in_file_ = samples;
  const hsize_t n1 = samples, n2[2] = {samples, assessments()}, n3[3] = {samples, assessments(), frames_};
  ok(H5Dset_extent(sample_.get(), &n1), file_, "truncate sample", 0);
  ok(H5Dset_extent(ok_.get(), n2), file_, "truncate ok", 0);
  for (std::size_t a = 0; a < arrays_.size(); ++a)
    ok(H5Dset_extent(arrays_dset_[a].get(), n3), file_, "truncate " + arrays_[a], 0);
  conditions_.truncate(n1, file_);
}

void SampleGrid::push(const SampleResult& r) {
  if (!enabled()) return;
  const std::size_t A = assessments(), F = frames_, first = buffered_ * A * F;
  for (auto& b : buffer_) b.resize(first + A * F, std::numeric_limits<double>::quiet_NaN());
  ok_buffer_.resize((buffered_ + 1) * A, 0);
  for_each_sample_row(study_, r, [&](const SampleRow& row) {
    std::size_t a = 0;
    while (a < A && !(feature_[a] == row.feature && crossings_[a] == row.crossings)) ++a;
    if (a == A) throw ResultsError(file_ + ": sample " + std::to_string(r.index) + ": a row of assessment " +
                                   row.feature + ", n = " + std::to_string(row.crossings) + " the study does not have");
    ok_buffer_[buffered_ * A + a] = row.ok ? 1 : 0;
    if (row.frame < 0 || static_cast<std::size_t>(row.frame) >= F) return;
    const auto j = static_cast<std::size_t>(row.frame);
    buffer_[0][first + a * F + j] = row.di;
    for (std::size_t s = 1; s < arrays_.size(); ++s)
      buffer_[s][first + a * F + j] = score_of(row, study_.scores.kinds[s - 1]);
    if (!have_position_) {
      position_values_.resize(F, std::numeric_limits<double>::quiet_NaN());
      position_values_[j] = row.position;
    }
  });
  // The positions are the same in every sample: written with the first one that has frames.
  if (!have_position_ && !position_values_.empty()) {
    write_all(position_.get(), H5T_NATIVE_DOUBLE, position_values_.data(), "position");
    have_position_ = true;
  }
  sample_buffer_.push_back(r.index);
  conditions_.push(study_, r.draw.scenario, r.draw.test);
  ++buffered_;
}

void SampleGrid::write(std::size_t n) {
  if (!enabled() || n == 0) return;
  const std::size_t A = assessments(), F = frames_;
  const hsize_t inner3[2] = {A, F}, inner2[1] = {A};
  append_rows(sample_.get(), H5T_NATIVE_UINT64, sample_buffer_.data(), 1, in_file_, n, nullptr, file_, "sample");
  append_rows(ok_.get(), H5T_NATIVE_UINT8, ok_buffer_.data(), 2, in_file_, n, inner2, file_, "ok");
  for (std::size_t a = 0; a < arrays_.size(); ++a) {
    append_rows(arrays_dset_[a].get(), H5T_NATIVE_DOUBLE, buffer_[a].data(), 3, in_file_, n, inner3, file_,
                arrays_[a]);
    buffer_[a].erase(buffer_[a].begin(), buffer_[a].begin() + static_cast<std::ptrdiff_t>(n * A * F));
  }
  conditions_.write(in_file_, n, file_);
  sample_buffer_.erase(sample_buffer_.begin(), sample_buffer_.begin() + static_cast<std::ptrdiff_t>(n));
  ok_buffer_.erase(ok_buffer_.begin(), ok_buffer_.begin() + static_cast<std::ptrdiff_t>(n * A));
  in_file_ += n;
  buffered_ -= n;
}

void SampleGrid::close() {
  sample_.reset();
  position_.reset();
  ok_.reset();
  arrays_dset_.clear();
  conditions_ = Conditions();
}

std::vector<std::string> SampleGrid::labels() const {
  std::vector<std::string> out;
  for (std::size_t a = 0; a < assessments(); ++a) out.push_back(feature_[a] + ":n" + std::to_string(crossings_[a]));
  return out;
}

Handle SampleGrid::fixed_dataset(hid_t group, const char* name, hid_t type, std::size_t n) {
  const hsize_t dims = n;
  Handle space(H5Screate_simple(1, &dims, nullptr), H5Sclose);
  return Handle(ok(H5Dcreate2(group, name, type, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), file_,
                   std::string("create ") + name),
                H5Dclose);
}

void SampleGrid::write_all(hid_t d, hid_t mem_t, const void* data, const char* name) {
  ok(H5Dwrite(d, mem_t, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), file_, std::string("write ") + name, 0);
}

Handle SampleGrid::fixed_strings(hid_t group, const char* name, const std::vector<std::string>& values) {
  const Handle t = vlen_string();
  Handle d = fixed_dataset(group, name, t.get(), values.size());
  std::vector<const char*> p;
  for (const auto& v : values) p.push_back(v.c_str());
  write_all(d.get(), t.get(), p.data(), name);
  return d;
}

Handle SampleGrid::grid_dataset(hid_t group, const char* name, int rank, hid_t type) {
  const hsize_t zero[3] = {0, assessments(), frames_}, max[3] = {H5S_UNLIMITED, assessments(), frames_};
  const hsize_t chunk[3] = {chunk_, assessments(), frames_};
  Handle space(H5Screate_simple(rank, zero, max), H5Sclose);
  Handle dcpl = chunked_plist(rank, chunk, file_);
  if (rank == 3) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    ok(H5Pset_fill_value(dcpl.get(), H5T_NATIVE_DOUBLE, &nan), file_, "fill value", 0);
  }
  return Handle(ok(H5Dcreate2(group, name, type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), file_,
                   std::string("create ") + name),
                H5Dclose);
}

}  // namespace driveby::montecarlo::detail
