#pragma once
// Fixture of Layering.InternalCheckRefusesAListedHeader: internal because the
// test lists it, not by a comment. Never compiled.
