// speechface io: mouth cues (models/cues.h) in Rhubarb Lip Sync's output formats, as its exporters
// write them: TSV (start, shape; a last line with the end and X), JSON and XML (metadata, then
// mouthCues with start, end, value), and Moho's switch data (.dat: "MohoSwitch1", then one line per
// cue, "frame shape", frames from 1 at the given rate; Preston Blair's drawing names on request).
#pragma once

#include <string>
#include <vector>

#include "models/cues.h"

namespace speechface::io {

enum class CueFormat { kTsv, kJson, kXml, kDat };
CueFormat parse_cue_format(const std::string& name);  // tsv | json | xml | dat; throws naming it

// sound_file: named in JSON's and XML's metadata (as given; Rhubarb writes the absolute path).
// duration_s: the end when there are no cues; else the last cue's end.
// dat_fps: .dat frames' rate, 24..100 as Rhubarb's; preston_blair: MBP etc E AI O U FV L rest.
std::string format_cues(const std::vector<models::MouthCue>& cues, CueFormat format, const std::string& sound_file,
                        double duration_s, double dat_fps = 24, bool preston_blair = false);

}  // namespace speechface::io
