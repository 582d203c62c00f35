// What a build without MPI (DRIVEBY_MPI=OFF) links in place of the target
// driveby::cluster (study_mpi.hpp): one rank, a Session that does nothing,
// and a Coordinator and Worker that are never constructed (world() is one
// rank, so the study runs in one process).
#include "montecarlo/cluster/study_mpi.hpp"

#include <stdexcept>
#include <string>

namespace driveby::montecarlo::cluster {

namespace mc = driveby::montecarlo;

Session::Session(int*, char***) {}
Session::~Session() = default;

World world() {
  if (launched_ranks() > 1)
    throw std::invalid_argument("started as one of " + std::to_string(launched_ranks()) +
                                " ranks by an MPI launcher, but this driveby was built without MPI (DRIVEBY_MPI=OFF): "
                                "every rank would run the whole study; rebuild with MPI or run one process");
  return {};
}

namespace {
[[noreturn]] void no_mpi() { throw std::logic_error("driveby was built without MPI"); }
}  // namespace

struct Coordinator::State {};
Coordinator::Coordinator(World) { no_mpi(); }
Coordinator::~Coordinator() = default;
void Coordinator::greet(const Hello&) { no_mpi(); }
mc::EngineSummary Coordinator::run(const mc::Study&, mc::EngineOptions, const mc::SampleSink&, std::atomic<bool>*) {
  no_mpi();
}
void Coordinator::finish(int) { no_mpi(); }
void Coordinator::refuse(int) noexcept {}

struct Worker::State {};
Worker::Worker(World) { no_mpi(); }
Worker::~Worker() = default;
void Worker::greet(const Hello&) { no_mpi(); }
Plan Worker::plan() { no_mpi(); }
mc::EngineSummary Worker::run(const mc::Study&, mc::EngineOptions, std::atomic<bool>*) { no_mpi(); }
int Worker::finish() { no_mpi(); }

}  // namespace driveby::montecarlo::cluster
