#pragma once
// Fixture of Layering.AppsCommonCheckRefusesAStudyInclude: the floor of
// apps/ reaching for the study it must know nothing of. Never compiled.
#include "montecarlo/study.hpp"
