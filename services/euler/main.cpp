// fgmcal-euler: the euler service as a process (see fgmcal/pipeline/euler.hpp).
#include "fgmcal/pipeline/main.hpp"
#include "fgmcal/pipeline/euler.hpp"

int main(int argc, char** argv) {
  return fgmcal::pipeline::service_main<fgmcal::pipeline::Euler>(argc, argv, "fgmcal-euler", "Euler angles FGM to star tracker per segment against the reference model");
}
