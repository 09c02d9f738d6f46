// fgmcal-scalar: the scalar service as a process (see fgmcal/pipeline/scalar.hpp).
#include "fgmcal/pipeline/main.hpp"
#include "fgmcal/pipeline/scalar.hpp"

int main(int argc, char** argv) {
  return fgmcal::pipeline::service_main<fgmcal::pipeline::Scalar>(argc, argv, "fgmcal-scalar", "daily scalar calibration of the FGM against the CDSM");
}
