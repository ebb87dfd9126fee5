// speechface models: mouth cues in Rhubarb Lip Sync's shapes, from the avatar controls, for 2-D rigs
// that switch drawings (Moho, OpenToonz, Spine, After Effects, Godot) and Rhubarb's file formats.
//
// Shapes (Rhubarb's README): A closed (P B M); B slightly open, teeth together (most consonants, EE);
// C open (EH AE); D wide open (AA); E slightly rounded (AO ER); F puckered (UW OW W); X rest. G (F/V)
// and H (L) need the labiodental and tongue-tip measures the controls do not have: never sent.
#pragma once

#include <string>
#include <vector>

namespace speechface::models {

// One frame's shape from its 17 controls (kNumControls, in [0, 1]) and its speech flag. The rule, in
// order: no speech -> X; jawOpen < 0.15 or mouthClose >= 0.5 -> A; rounded (max(mouthPucker, ou)
// >= 0.35) with jawOpen < 0.35 -> F; max(mouthFunnel, oh) >= 0.3 -> E; then by jawOpen: < 0.35 B,
// < 0.55 C, else D. Round thresholds, set by hand (docs/CLI.md "cues" has their score).
char mouth_shape(const float* controls, bool speech);

struct MouthCue {
  double start_s = 0, end_s = 0;
  char shape = 'X';
};

// Per-frame shapes (frame n at n / frame_rate_hz) -> contiguous cues from 0 to duration_s. A run
// shorter than one frame at hold_fps is merged into the cue before it (the first into the one after),
// so no drawing flickers for less than a frame of the animation; times on Rhubarb's 10 ms grid.
// Throws std::invalid_argument for hold_fps outside (0, 100] or a non-positive duration.
std::vector<MouthCue> mouth_cues(const std::vector<char>& shapes, double frame_rate_hz, double duration_s, double hold_fps);

}  // namespace speechface::models
