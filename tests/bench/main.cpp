// snomote-bench SUBCOMMAND [options]: the benchmark program (../shared/BENCH.md).
#include <cstdio>
#include <cstring>

#include "bench.h"

namespace {

struct Subcommand {
    const char* name;
    int (*run)(const snomote::bench::Args&);
    const char* help;
};

// One row per benchmark.
const Subcommand kSubcommands[] = {
    {"scheduler", snomote::bench::benchScheduler,
     "[--rate-hz N --seconds S]  period jitter and overhead per tick"},
    {"horizon", snomote::bench::benchHorizon,
     "[--images DIR --masks DIR] [--data-root DIR] [--methods HL,AHT,AHT-S,RG] [--limit N]\n"
     "             [--width W --height H] [--dump DIR] [--per-frame] [--threads N]\n"
     "             [--set section.key=value]  ground segmentation error vs masks"},
    {"render", snomote::bench::benchRender,
     "[--width W --height H] [--frames N]  simulator ms per frame, SIFT raw/CLAHE counts"},
    {"nmea", snomote::bench::benchNmea,
     "[--dump] [--passes N] [FILE...]  NMEA parse throughput, or each log's fixes"},
    {"slope", snomote::bench::benchSlope,
     "[--frames N] [--config FILE]  visual vs true slope, dense and sparse"},
    {"control", snomote::bench::benchControl,
     "[--trials N] [--modes a,b] [--knobs k,..|none] [--curve PREFIX]  table 3 closed loop"},
    {"control-tick", snomote::bench::benchControlTick,
     "[--ticks N]  the control stage alone, time per tick (for callgrind)"},
    {"mission", snomote::bench::benchMission,
     "[--config FILE] [--scenario NAME] [--max-s S] [--features config|on|off] [--set K=V]  the daemon's whole mission on a simulator scenario"},
    {"features", snomote::bench::benchFeatures,
     "[--scenario NAME] [--frames N] [--detectors orb,gftt,harris,sift,akaze,mser] [--width W]\n"
     "             [--frames-hz F] [--capacity C] [--threads N]  tables 4-5: inliers per detector"},
    {"slam", snomote::bench::benchSlam,
     "[--scenario NAME] [--particles N] [--gps thesis|realistic]  FastSLAM + GPS vs truth"},
};

void usage() {
    std::fprintf(stderr, "usage: snomote-bench SUBCOMMAND [options]\n");
    for (const Subcommand& s : kSubcommands) std::fprintf(stderr, "  %-10s %s\n", s.name, s.help);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        usage();
        return 2;
    }
    for (const Subcommand& s : kSubcommands) {
        if (std::strcmp(argv[1], s.name) == 0) return s.run(snomote::bench::Args(argv + 2, argv + argc));
    }
    std::fprintf(stderr, "snomote-bench: unknown subcommand '%s'\n", argv[1]);
    usage();
    return 2;
}
