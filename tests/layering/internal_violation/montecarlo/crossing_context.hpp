#pragma once
// Internal to the engine (fixture of Layering.InternalCheckRefuses*): found
// internal by this comment. Never compiled.
