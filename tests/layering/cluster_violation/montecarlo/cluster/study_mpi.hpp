#pragma once
// Fixture of Layering.ClusterCheckRefusesAnotherCaller: the MPI driver's
// interface. Never compiled.
