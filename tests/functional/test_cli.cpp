// The command line on bad input: a one-line error naming the file/line/flag, non-zero exit,
// and no output file left behind.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "common.h"
#include "models/eval.h"

using namespace speechface;

namespace {
struct Run {
  int code;
  std::string err;
};

Run run(const std::string& args) {
  const std::string err_path = ::testing::TempDir() + "/cli_stderr." + std::to_string(getpid()) + ".txt";
  const std::string cmd = std::string(SPEECHFACE_CLI) + " " + args + " >/dev/null 2>" + err_path;
  const int status = std::system(cmd.c_str());
  std::ifstream in(err_path);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ss.str()};
}

// Per process: ctest runs this binary's tests in parallel processes.
std::string tmp(const std::string& name) { return ::testing::TempDir() + "/" + std::to_string(getpid()) + "-" + name; }

void write(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::trunc) << text;
}

std::string stem(const std::string& rel) { return data_dir() + "/stem-e2va/" + rel; }

// A model trained once for the synth/eval error cases.
const std::string& small_model() {
  static const std::string path = [] {
    const std::string man = tmp("small.tsv");
    write(man, "utt\taudio\ttrajectory\tlabels\nCXYFNE01\t" + stem("audio/CXYFNE01.wav") + "\t" + stem("ema/CXYFNE01.csv") +
                   "\t\nCXYFNE02\t" + stem("audio/CXYFNE02.wav") + "\t" + stem("ema/CXYFNE02.csv") + "\t\n");
    const std::string out = tmp("small.sfm");
    const auto r = run("train --manifest " + man + " --out " + out);
    EXPECT_EQ(r.code, 0) << r.err;
    return out;
  }();
  return path;
}
}  // namespace

TEST(Cli, MissingManifestIsNamed) {
  const auto r = run("train --manifest /nope/m.tsv --out " + tmp("m1.sfm"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("/nope/m.tsv"), std::string::npos) << r.err;
  EXPECT_FALSE(io::file_exists(tmp("m1.sfm")));
}

TEST(Cli, ManifestRowPointingNowhereNamesTheLine) {
  const std::string man = tmp("bad_row.tsv");
  write(man, "utt\taudio\ttrajectory\tlabels\nx\t/nowhere/x.wav\t/nowhere/x.csv\t\n");
  const auto r = run("train --manifest " + man + " --out " + tmp("m2.sfm"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find(man + ":2"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("/nowhere/x.wav"), std::string::npos) << r.err;
}

TEST(Cli, EmptyCorpusIsAnError) {
  const std::string man = tmp("empty.tsv");
  write(man, "utt\taudio\ttrajectory\tlabels\n");
  const auto r = run("train --manifest " + man + " --out " + tmp("m3.sfm"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("no utterances"), std::string::npos) << r.err;
}

TEST(Cli, BadTrajectoryCsvNamesLineAndColumn) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE01.wav");
  const std::string csv = tmp("bad.csv"), man = tmp("bad_csv.tsv");
  write(csv, "time_s,UL_x,UL_z\n0.0,1.0,2.0\n0.004,1.0,abc\n");
  write(man, "utt\taudio\ttrajectory\tlabels\nu\t" + stem("audio/CXYFNE01.wav") + "\t" + csv + "\t\n");
  auto r = run("train --manifest " + man + " --out " + tmp("m4.sfm"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find(csv + ":3"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("UL_z"), std::string::npos) << r.err;
  write(csv, "time_s,UL_x,UL_z\n0.0,1.0\n");  // a missing column
  r = run("train --manifest " + man + " --out " + tmp("m4.sfm"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("expected 3"), std::string::npos) << r.err;
  // A time column that is not in seconds (a fuzz finding: 3e-11 s rows made resampling run for minutes).
  write(csv, "time_s,UL_x,UL_z\n0,1.0,2.0\n0.00000000003,1.3,2.0\n");
  r = run("train --manifest " + man + " --out " + tmp("m4.sfm"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find(csv), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("is time_s in seconds"), std::string::npos) << r.err;
  EXPECT_FALSE(io::file_exists(tmp("m4.sfm")));
}

TEST(Cli, TrajectoryMuchShorterThanAudioIsAnError) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE01.wav");
  const std::string csv = tmp("short.csv"), man = tmp("short.tsv");
  std::string body = "time_s,UL_x,UL_z\n";
  for (int i = 0; i < 100; ++i) body += std::to_string(i * 0.004) + ",1.0,2.0\n";  // 0.4 s
  write(csv, body);
  write(man, "utt\taudio\ttrajectory\tlabels\nu\t" + stem("audio/CXYFNE01.wav") + "\t" + csv + "\t\n");
  const auto r = run("train --manifest " + man + " --out " + tmp("m5.sfm"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("lasts"), std::string::npos) << r.err;
}

TEST(Cli, BrokenWavIsNamed) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE01.wav");
  const std::string wav = tmp("broken.wav");
  write(wav, "RIFF\x10\0\0\0WAVEfmt garbage");
  const auto r = run("synth --model " + small_model() + " --audio " + wav + " --out " + tmp("o1.csv"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find(wav), std::string::npos) << r.err;
  EXPECT_FALSE(io::file_exists(tmp("o1.csv")));
}

TEST(Cli, SilenceSynthesizesFiniteFrames) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE01.wav");
  const std::string wav = tmp("silence.wav"), out = tmp("o2.csv");
  io::write_wav(wav, std::vector<float>(16000, 0.0f), 16000);
  const auto r = run("synth --model " + small_model() + " --audio " + wav + " --out " + out);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream in(out);
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("time_s,pc1,", 0), 0u) << header;
  EXPECT_NE(header.find(",UL_x,UL_y,UL_z,"), std::string::npos) << header;
  int rows = 0;
  while (std::getline(in, line)) {
    ++rows;
    EXPECT_EQ(line.find("nan"), std::string::npos) << line;
  }
  EXPECT_EQ(rows, 60);
}

TEST(Cli, OtherRateAudioIsResampled) {
  REQUIRE_DATA("fixtures/emu/audio/dfgspp_mo1_prosody_0020.wav");
  const std::string out = tmp("o3.csv");
  const auto r = run("synth --model " + small_model() + " --audio " + data_dir() +
                     "/fixtures/emu/audio/dfgspp_mo1_prosody_0020.wav --out " + out);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream in(out);
  int rows = -1;
  for (std::string l; std::getline(in, l);) ++rows;
  EXPECT_NEAR(rows, 240, 1);  // 4.0 s at 24 kHz -> 240 frames of 60 Hz
}

TEST(Cli, LabelsWithTextFreeModelAndLabelsOutsideAudio) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE01.wav");
  const std::string lab = tmp("l.lab");
  write(lab, "0 0.5 a\n0.5 40.0 b\n");
  auto r = run("synth --model " + small_model() + " --audio " + stem("audio/CXYFNE01.wav") + " --labels " + lab +
               " --out " + tmp("o4.csv"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("without labels"), std::string::npos) << r.err;
  r = run("similarity --model " + small_model());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("without phone labels"), std::string::npos) << r.err;
}

TEST(Cli, LabelsOutsideTheAudioAreNamed) {
  REQUIRE_DATA("fixtures/hprc/labelled.tsv");
  const std::string model = tmp("hprc.sfm"), lab = tmp("far.lab");
  auto r = run("train --manifest " + data_dir() + "/fixtures/hprc/labelled.tsv --out " + model);
  ASSERT_EQ(r.code, 0) << r.err;
  write(lab, "0 0.5 sp\n0.5 40.0 AH0\n");
  r = run("synth --model " + model + " --audio " + data_dir() + "/fixtures/hprc/audio/F01_B01_S01_R01_N.wav --labels " +
          lab + " --out " + tmp("o5.csv"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find(lab), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("past the audio"), std::string::npos) << r.err;
  EXPECT_FALSE(io::file_exists(tmp("o5.csv")));
  r = run("similarity --model " + model);
  EXPECT_EQ(r.code, 0) << r.err;
}

TEST(Cli, ModelOfAnotherVersionOrCorruptIsNamed) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE01.wav");
  std::ifstream in(small_model(), std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string bad = tmp("v4.sfm");
  auto b = bytes;
  b[8] = static_cast<char>(models::Model::kVersion + 1);  // a version from the future
  std::ofstream(bad, std::ios::binary | std::ios::trunc) << b;
  auto r = run("synth --model " + bad + " --audio " + stem("audio/CXYFNE01.wav") + " --out " + tmp("o6.csv"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("version " + std::to_string(models::Model::kVersion + 1)), std::string::npos) << r.err;
  std::ofstream(bad, std::ios::binary | std::ios::trunc) << bytes.substr(0, bytes.size() / 2);
  r = run("synth --model " + bad + " --audio " + stem("audio/CXYFNE01.wav") + " --out " + tmp("o6.csv"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("truncated"), std::string::npos) << r.err;
  EXPECT_FALSE(io::file_exists(tmp("o6.csv")));
}

TEST(Cli, BadFlagsAreRejected) {
  auto r = run("synth --model x --audio y --out z --smoother gaussian");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("gaussian"), std::string::npos) << r.err;
  r = run("train --manifest x --out y --lpc-order 99");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("--lpc-order"), std::string::npos) << r.err;
}

namespace {
std::string slurp(const std::string& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
}  // namespace

// The live pipeline from a file is the same computation as offline synthesis with the causal
// triangle: byte-identical CSVs, the points and PCs (--no-controls: synth's own columns) and the
// avatar controls (synth --controls-out).
TEST(Cli, LiveFromFileEqualsOfflineCausalSynthesis) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE11.wav");
  const std::string wav = stem("audio/CXYFNE11.wav"), off = tmp("off.csv"), ctl = tmp("off-controls.csv"),
                    live = tmp("live.csv"), bare = tmp("live-bare.csv");
  auto r = run("synth --model " + small_model() + " --audio " + wav + " --smoother causal-triangular --energy-ref live --out " + off +
               " --controls-out " + ctl);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("delay"), std::string::npos) << "the causal smoother states its delay: " << r.err;
  r = run("live --model " + small_model() + " --input " + wav + " --out " + bare + " --no-controls");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string a = slurp(off), b = slurp(bare);
  EXPECT_GT(std::count(a.begin(), a.end(), '\n'), 150);
  EXPECT_EQ(a, b) << "live --input --no-controls and synth --smoother causal-triangular differ";
  EXPECT_NE(r.err.find("summary"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("frame queue 0 frames"), std::string::npos) << r.err;
  r = run("live --model " + small_model() + " --input " + wav + " --out " + live);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string with = slurp(live), controls = slurp(ctl);
  EXPECT_NE(with.substr(0, with.find('\n')).find(",bs_jawOpen,"), std::string::npos) << with.substr(0, 400);
  EXPECT_NE(with.substr(0, with.find('\n')).find(",vis_aa,"), std::string::npos) << with.substr(0, 400);
  EXPECT_EQ(with, join_csv_columns(a, controls)) << "live controls differ from synth --controls-out";
}

// A microphone's rates: live from a 44.1 or 48 kHz file and offline synthesis of that same file read
// through the same decimator to 16 kHz: byte-identical frames.
TEST(Cli, LiveAtMicrophoneRatesEqualsOfflineOfTheSameFile) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE11.wav");
  const std::string wav = stem("audio/CXYFNE11.wav");
  for (int rate : {44100, 48000}) {
    const std::string w = tmp("mic" + std::to_string(rate) + ".wav"), off = tmp("mic-off.csv"), live = tmp("mic-live.csv");
    io::write_wav(w, io::resample(io::read_audio(wav, 16000), 16000, rate), rate, /*float32=*/true);
    auto r = run("synth --model " + small_model() + " --audio " + w + " --smoother causal-triangular --energy-ref live --out " + off);
    ASSERT_EQ(r.code, 0) << r.err;
    r = run("live --model " + small_model() + " --input " + w + " --out " + live + " --no-controls");
    ASSERT_EQ(r.code, 0) << r.err;
    const std::string a = slurp(off), b = slurp(live);
    EXPECT_GT(std::count(a.begin(), a.end(), '\n'), 150) << rate;
    EXPECT_EQ(a, b) << rate << " Hz: live --input and synth of the same file differ";
  }
}

// Every command that takes a model defaults to the built-in one, synth too: without --model it
// gives the frames of the built-in's file, byte for byte, and says which model it used in errors.
TEST(Cli, SynthDefaultsToTheBuiltInModel) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE11.wav");
  const std::string wav = stem("audio/CXYFNE11.wav"), a = tmp("builtin-default.csv"), b = tmp("builtin-file.csv");
  auto r = run("synth --audio " + wav + " --out " + a);
  ASSERT_EQ(r.code, 0) << r.err;
  r = run("synth --model " + std::string(SPEECHFACE_SOURCE_DIR) + "/models/builtin/stem-pooled.sfm --audio " + wav + " --out " + b);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_GT(slurp(a).size(), 10000u);
  EXPECT_EQ(slurp(a), slurp(b)) << "synth without --model is not the built-in model";
  r = run("synth --audio " + wav + " --labels " + wav + " --out " + tmp("builtin-labels.csv"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("the built-in model was trained without labels"), std::string::npos) << r.err;
}

// --low-latency is one preset: the held triangle and the built-in's 20 ms twin. From a file, live
// equals synth with that model and smoother (byte for byte), its budget is one frame (16.7 ms) and
// 5 ms (half of the 10 ms shorter window) below the default's, and a model file keeps its window,
// with a note saying so.
TEST(Cli, LowLatencyIsTheHeldTriangleAndTheTwentyMsTwin) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE11.wav");
  const std::string wav = stem("audio/CXYFNE11.wav"), off = tmp("ll-off.csv"), live = tmp("ll-live.csv"), dflt = tmp("ll-default.csv");
  const std::string twin = std::string(SPEECHFACE_SOURCE_DIR) + "/models/builtin/stem-pooled-20ms.sfm";
  auto r = run("synth --model " + twin + " --audio " + wav + " --smoother held-triangular --energy-ref live --out " + off);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("held-triangular smoother delay 1 frames"), std::string::npos) << r.err;
  r = run("live --low-latency --input " + wav + " --no-controls --out " + live);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("built-in low-latency model (20 ms window)"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(live), slurp(off)) << "live --low-latency and synth --model stem-pooled-20ms.sfm --smoother held-triangular differ";
  const auto budget_ms = [](const std::string& err) {
    const auto at = err.find("latency budget ");
    return at == std::string::npos ? -1.0 : std::stod(err.substr(at + 15));
  };
  const double low = budget_ms(r.err);
  r = run("live --input " + wav + " --no-controls --out " + dflt);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(slurp(dflt), slurp(live));
  EXPECT_NEAR(budget_ms(r.err) - low, 1000.0 / 60 + 5.0, 1.5) << r.err;  // (each holds its own timed compute)
  r = run("live --low-latency --model " + small_model() + " --input " + wav + " --no-controls --out " + tmp("ll-own.csv"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("--low-latency keeps"), std::string::npos) << "a 30 ms model's window is kept, and said: " << r.err;
  EXPECT_NE(r.err.find("30 ms analysis window"), std::string::npos) << r.err;
}

// Paced mode (--realtime): the file plays as a device would, one block per block duration, so the run
// takes the audio's length (not the fraction of it lossless mode takes), and with nothing dropped
// the frames still equal offline causal synthesis.
TEST(Cli, LiveRealtimeIsPacedAndEqualsOffline) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE11.wav");
  const std::string wav = stem("audio/CXYFNE11.wav"), off = tmp("rt-off.csv"), live = tmp("rt-live.csv");
  auto r = run("synth --model " + small_model() + " --audio " + wav + " --smoother causal-triangular --energy-ref live --out " + off);
  ASSERT_EQ(r.code, 0) << r.err;
  const double audio_s = static_cast<double>(io::read_audio(wav, 16000).size()) / 16000;
  const auto t0 = std::chrono::steady_clock::now();
  r = run("live --model " + small_model() + " --input " + wav + " --realtime --no-controls --out " + live);
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_GT(wall_s, 0.95 * audio_s) << "paced: " << audio_s << " s of audio took " << wall_s << " s";
  EXPECT_NE(r.err.find("drops: audio queue 0 blocks, frame queue 0 frames"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(live), slurp(off)) << "live --input --realtime and synth --smoother causal-triangular differ";
}

// Eq. 5's energy term: live and offline differ only in E_ref (offline: the utterance's loudest frame;
// live: max(P, the loudest so far)). With E_ref as live (--energy-ref live) synth equals live (the
// tests above); with the utterance's it differs but follows closely; with beta = 0 the term is off
// and the frames change (the term is in use).
TEST(Cli, EnergyTermLiveAndOfflineDifferOnlyInEref) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE11.wav");
  const std::string wav = stem("audio/CXYFNE11.wav"), live = tmp("e-live.csv"), utt = tmp("e-utt.csv"), asl = tmp("e-live-ref.csv"),
                    off = tmp("e-off.csv");
  ASSERT_EQ(run("live --model " + small_model() + " --input " + wav + " --no-controls --out " + live).code, 0);
  ASSERT_EQ(run("synth --model " + small_model() + " --audio " + wav + " --smoother causal-triangular --energy-ref live --out " + asl).code, 0);
  ASSERT_EQ(run("synth --model " + small_model() + " --audio " + wav + " --smoother causal-triangular --out " + utt).code, 0);
  ASSERT_EQ(run("synth --model " + small_model() + " --audio " + wav + " --smoother causal-triangular --energy-weight 0 --out " + off).code, 0);
  EXPECT_EQ(slurp(live), slurp(asl));
  EXPECT_NE(slurp(utt), slurp(asl)) << "E_ref should matter at the start of the utterance, before its loudest frame";
  EXPECT_NE(slurp(off), slurp(utt)) << "beta = 0 turns the energy term off";
  const auto col = [](const std::string& csv, int c) {
    std::istringstream in(csv);
    std::string line, cell;
    std::getline(in, line);
    std::vector<double> v;
    while (std::getline(in, line)) {
      std::istringstream rr(line);
      for (int i = 0; i <= c; ++i) std::getline(rr, cell, ',');
      v.push_back(std::stod(cell));
    }
    return v;
  };
  const auto a = col(slurp(live), 1), b = col(slurp(utt), 1);  // PC 1
  ASSERT_EQ(a.size(), b.size());
  const std::vector<uint8_t> mask(a.size(), 1);
  EXPECT_GT(models::pearson(a.data(), b.data(), static_cast<int64_t>(a.size()), 1, 1, mask), 0.95);
}

// The path every real microphone takes: a dev utterance at 48 kHz through the live stream resampler
// follows the offline synthesis of its 16 kHz original (the resampler's quality decides this).
TEST(Cli, LiveAt48kHzFollowsOffline16kHz) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE11.wav");
  const std::string wav = stem("audio/CXYFNE11.wav"), w48 = tmp("in48.wav"), off = tmp("off16.csv"), live = tmp("live48.csv");
  io::write_wav(w48, io::resample(io::read_audio(wav, 16000), 16000, 48000), 48000, /*float32=*/true);
  ASSERT_EQ(run("synth --model " + small_model() + " --audio " + wav + " --smoother causal-triangular --energy-ref live --out " + off).code, 0);
  const auto r = run("live --model " + small_model() + " --input " + w48 + " --out " + live + " --no-controls");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("+ resampler 1.6 ms"), std::string::npos) << "the budget counts the decimator: " << r.err;
  auto aperture = [](const std::string& csv) {
    std::istringstream in(csv);
    std::string line, cell;
    std::getline(in, line);
    std::vector<std::string> head;
    for (std::istringstream h(line); std::getline(h, cell, ',');) head.push_back(cell);
    const auto ul = std::find(head.begin(), head.end(), "UL_z") - head.begin(), ll = std::find(head.begin(), head.end(), "LL_z") - head.begin();
    std::vector<double> a;
    while (std::getline(in, line)) {
      std::vector<double> row;
      for (std::istringstream rr(line); std::getline(rr, cell, ',');) row.push_back(std::stod(cell));
      a.push_back(row[ul] - row[ll]);
    }
    return a;
  };
  const auto a = aperture(slurp(off)), b = aperture(slurp(live));
  ASSERT_EQ(a.size(), b.size());
  const std::vector<uint8_t> mask(a.size(), 1);
  const double rr = models::pearson(a.data(), b.data(), static_cast<int64_t>(a.size()), 1, 1, mask);
  std::cerr << "48 kHz live vs 16 kHz offline: aperture r " << rr << "\n";
  EXPECT_GT(rr, 0.99);
}

// Unseen speakers, as every user of the built-in model is: each STEM-E2VA speaker held out of
// training and evaluated on its dev set. Floors a broken pipeline cannot reach (the figures are in
// scripts/reproduce/results.sh's table).
TEST(Cli, LeaveOneSpeakerOutBeatsFloors) {
  REQUIRE_DATA("stem-e2va/CXY-train.tsv");
  std::string args = "eval --leave-one-speaker-out --json";
  for (const char* s : {"CXY", "DPM", "JJW"}) args += " --manifest " + stem(std::string(s) + "-train.tsv") + ":" + stem(std::string(s) + "-dev.tsv");
  const std::string out = tmp("loso.json");
  const std::string cmd = std::string(SPEECHFACE_CLI) + " " + args + " > " + out + " 2>/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const std::string j = slurp(out);
  const auto held = std::count(j.begin(), j.end(), '{') - 2;  // top level + mean
  EXPECT_EQ(held, 3) << j;
  const auto mean_at = j.find("\"mean\"");
  ASSERT_NE(mean_at, std::string::npos) << j;
  const auto ap_at = j.find("\"aperture\":", mean_at);
  ASSERT_NE(ap_at, std::string::npos) << j;
  const double ap = std::atof(j.c_str() + ap_at + 11);
  std::cerr << "leave one speaker out: mean aperture r " << ap << "\n";
  EXPECT_GT(ap, 0.45) << j;
  size_t at = 0;
  int n = 0;
  while ((at = j.find("\"aperture\":", at + 1)) != std::string::npos && at < mean_at) {
    EXPECT_GT(std::atof(j.c_str() + at + 11), 0.3) << j;
    ++n;
  }
  EXPECT_EQ(n, 3);
}

// Batch synthesis: a manifest on 2 threads gives, file by file, exactly what one-by-one `synth`
// gives; the shards i/3 (i = 0, 1, 2) cover the manifest exactly once and their union is the same.
TEST(Cli, BatchSynthEqualsOneByOneAndShardsCoverOnce) {
  REQUIRE_DATA("stem-e2va/CXY-dev.tsv");
  const std::string a = stem("CXY-dev.tsv"), b = stem("DPM-dev.tsv"), dir = tmp("batch"), shards = tmp("shards");
  auto r = run("synth --model " + small_model() + " --manifest " + a + " --manifest " + b + " --out-dir " + dir + " --jobs 2 --controls");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("on 2 threads"), std::string::npos) << r.err;
  const auto rows_a = io::read_manifest(a), rows_b = io::read_manifest(b);
  std::vector<io::ManifestRow> rows(rows_a);
  rows.insert(rows.end(), rows_b.begin(), rows_b.end());
  ASSERT_GE(rows.size(), 4u);
  for (const auto& row : rows) {
    const std::string one = tmp("one-" + row.utt + ".csv");
    ASSERT_EQ(run("synth --model " + small_model() + " --audio " + row.audio + " --out " + one + " --controls-out " + one + ".c").code, 0);
    EXPECT_EQ(slurp(dir + "/" + row.utt + ".csv"), slurp(one)) << row.utt;
    EXPECT_EQ(slurp(dir + "/" + row.utt + ".controls.csv"), slurp(one + ".c")) << row.utt;
  }
  size_t total = 0;
  for (int i = 0; i < 3; ++i) {
    r = run("synth --model " + small_model() + " --manifest " + a + " --manifest " + b + " --out-dir " + shards + " --shard " +
            std::to_string(i) + "/3");
    ASSERT_EQ(r.code, 0) << r.err;
    const auto at = r.err.find("synth: ");
    ASSERT_NE(at, std::string::npos) << r.err;
    total += std::stoul(r.err.substr(at + 7));
  }
  EXPECT_EQ(total, rows.size()) << "each row in exactly one shard";
  for (const auto& row : rows) EXPECT_EQ(slurp(shards + "/" + row.utt + ".csv"), slurp(dir + "/" + row.utt + ".csv")) << row.utt;
  // Bad shard specs and a row that fails are named.
  EXPECT_NE(run("synth --model " + small_model() + " --manifest " + a + " --out-dir " + shards + " --shard 3/3").code, 0);
  const std::string bad = tmp("bad.tsv");
  write(bad, "utt\taudio\nok\t" + rows[0].audio + "\nbroken\t" + tmp("bad.tsv") + "\n");
  r = run("synth --model " + small_model() + " --manifest " + bad + " --out-dir " + tmp("badout"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("(broken)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("1 of 2 files"), std::string::npos) << r.err;
  EXPECT_TRUE(io::file_exists(tmp("badout") + "/ok.csv"));
}

TEST(Cli, LiveJsonLinesCarryEveryField) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE11.wav");
  const std::string out = tmp("live.jsonl");
  const auto r = run("live --model " + small_model() + " --input " + stem("audio/CXYFNE11.wav") + " --sink jsonl --out " + out +
                     " --duration 1");
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream in(out);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    for (const char* key : {"\"frame\"", "\"pose_time_s\"", "\"capture_time_s\"", "\"emit_time_s\"", "\"speech\"",
                            "\"pcs\"", "\"points\"", "\"aperture_mm\"", "\"blendshapes\":{\"jawOpen\"", "\"visemes\":{\"aa\""})
      ASSERT_NE(line.find(key), std::string::npos) << key << " missing in " << line;
  }
  EXPECT_NEAR(n, 60, 8) << "one second of 60 Hz frames";
}

TEST(Cli, LiveInputErrorsAreNamed) {
  const auto r = run("live --model " + small_model() + " --input /nonexistent/speech.wav --out " + tmp("l2.csv"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("/nonexistent/speech.wav"), std::string::npos) << r.err;
  EXPECT_FALSE(io::file_exists(tmp("l2.csv")));
  const auto m = run("live --model /nonexistent/model.sfm --input x.wav");
  EXPECT_NE(m.code, 0);
  EXPECT_NE(m.err.find("/nonexistent/model.sfm"), std::string::npos) << m.err;
}

// The README's main job: built-in model, espeak-ng speech, real-time pipeline, summary and plot.
TEST(Cli, DemoRunsEndToEnd) {
  if (std::system("command -v espeak-ng >/dev/null 2>&1") != 0) SKIP_OR_FAIL("espeak-ng not installed (scripts/ci/setup.sh)");
  const std::string svg = tmp("demo.svg"), out = tmp("demo.csv"), csvg = tmp("demo-controls.svg");
  const auto r = run("demo --text 'hello world' --out " + out + " --svg " + svg + " --controls-svg " + csvg);
  EXPECT_NE(slurp(csvg).find("jawOpen"), std::string::npos) << "controls plot";
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("latency budget"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("capture-to-emit"), std::string::npos) << r.err;
  const std::string plot = slurp(svg);
  EXPECT_NE(plot.find("<svg"), std::string::npos) << plot.substr(0, 200);
  EXPECT_NE(plot.find("</svg>"), std::string::npos) << "plot not closed";
  const std::string csv = slurp(out);
  EXPECT_GT(std::count(csv.begin(), csv.end(), '\n'), 30);
}

// Found by fuzz_audio: float samples of 1e30 overflowed the resampler to Inf. Now clamped (and NaN/Inf
// replaced), so synthesis of such a file is finite; an absurd sample rate is a clear error.
TEST(Cli, HugeFloatSamplesAndAbsurdRatesAreHandled) {
  REQUIRE_DATA("stem-e2va/audio/CXYFNE01.wav");
  std::vector<float> x(22050);
  for (size_t i = 0; i < x.size(); ++i) x[i] = (i % 97 == 0) ? 1e30f : (i % 101 == 0 ? -3e38f : 0.1f * std::sin(0.05f * i));
  const std::string wav = tmp("huge.wav"), out = tmp("huge.csv");
  io::write_wav(wav, x, 22050, /*float32=*/true);
  auto r = run("synth --model " + small_model() + " --audio " + wav + " --out " + out);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream in(out);
  std::string line;
  int rows = 0;
  while (std::getline(in, line)) {
    ++rows;
    EXPECT_EQ(line.find("nan"), std::string::npos) << line;
    EXPECT_EQ(line.find("inf"), std::string::npos) << line;
  }
  EXPECT_EQ(rows, 61);
  const std::string fast = tmp("fast.wav");
  io::write_wav(fast, std::vector<float>(1000, 0.1f), 1000000, true);
  r = run("synth --model " + small_model() + " --audio " + fast + " --out " + tmp("fast.csv"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("1000000 Hz"), std::string::npos) << r.err;
}

// Eq. 5's weights fitted across speakers (train, one manifest a speaker): two STEM-E2VA speakers'
// dev texts (small, for time) give 20 weights and a beta stored in the model, the inner
// cross-speaker r printed before and after (after >= before: the search only keeps steps that
// raise it); one speaker keeps a = 1; --fit-weights full with one speaker is an error naming why;
// --weights-from copies them.
TEST(Cli, TrainFitsEq5WeightsAcrossSpeakersOnly) {
  REQUIRE_DATA("stem-e2va/CXY-dev.tsv");
  const std::string two = tmp("fit2.sfm"), one = tmp("fit1.sfm"), copy = tmp("fitcopy.sfm");
  auto r = run("train --manifest " + stem("CXY-dev.tsv") + " --manifest " + stem("DPM-dev.tsv") + " --out " + two);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto at = r.err.find("inner cross-speaker aperture r ");
  ASSERT_NE(at, std::string::npos) << r.err;
  const double before = std::atof(r.err.c_str() + at + 31);
  const auto arrow = r.err.find("-> ", at);
  ASSERT_NE(arrow, std::string::npos) << r.err;
  const double after = std::atof(r.err.c_str() + arrow + 3);
  std::cerr << "fit: inner r " << before << " -> " << after << "\n";
  EXPECT_GT(before, 0.2);
  EXPECT_GE(after, before);
  const auto m2 = models::load_model(two);
  ASSERT_EQ(m2.codebook.lsf_weight.size(), 20u);
  EXPECT_GE(m2.codebook.fitted_energy_weight, 0.0);
  bool moved = false;
  for (float a : m2.codebook.lsf_weight) moved |= a != 1.0f;
  EXPECT_TRUE(moved || after == before) << "no weight moved, yet r rose";
  r = run("train --manifest " + stem("CXY-dev.tsv") + " --out " + one);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find("Eq. 5 weights fitted"), std::string::npos) << r.err;
  EXPECT_FALSE(models::load_model(one).codebook.has_lsf_weights());
  r = run("train --manifest " + stem("CXY-dev.tsv") + " --fit-weights full --out " + tmp("fitbad.sfm"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("needs two or more speakers"), std::string::npos) << r.err;
  r = run("train --manifest " + stem("CXY-dev.tsv") + " --weights-from " + two + " --out " + copy);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto mc = models::load_model(copy);
  EXPECT_EQ(mc.codebook.lsf_weight, m2.codebook.lsf_weight);
  EXPECT_EQ(mc.codebook.fitted_energy_weight, m2.codebook.fitted_energy_weight);
}

// --speaker-from-name: the fit's speakers from the utterance names of one manifest (two speakers'
// dev texts in one file here): the same two groups, so the same weights as one manifest each; a
// pattern that misses a name is an error naming the utterance.
TEST(Cli, SpeakerFromNameGroupsOneManifest) {
  REQUIRE_DATA("stem-e2va/CXY-dev.tsv");
  const std::string both = tmp("both-dev.tsv");
  {
    std::ofstream out(both);
    out << "utt\taudio\ttrajectory\tlabels\n";
    for (const char* s : {"CXY-dev.tsv", "DPM-dev.tsv"})
      for (const auto& r : io::read_manifest(stem(s))) out << r.utt << "\t" << r.audio << "\t" << r.trajectory << "\t\n";
  }
  const std::string by_name = tmp("fit-name.sfm"), by_file = tmp("fit-file.sfm");
  auto r = run("train --manifest " + both + " --speaker-from-name '^([A-Z]{3})' --out " + by_name);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("fitted across 2 speakers (CXY, DPM)"), std::string::npos) << r.err;
  r = run("train --manifest " + stem("CXY-dev.tsv") + " --manifest " + stem("DPM-dev.tsv") + " --out " + by_file);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(models::load_model(by_name).codebook.lsf_weight, models::load_model(by_file).codebook.lsf_weight);
  r = run("train --manifest " + both + " --speaker-from-name '^DPM' --out " + tmp("fit-bad.sfm"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("does not match utterance 'CXY"), std::string::npos) << r.err;
}
