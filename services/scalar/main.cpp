// fgmcal-scalar: see fgmcal/pipeline/services.hpp.
#include "fgmcal/pipeline/services.hpp"

int main(int argc, char** argv) { return fgmcal::pipeline::service_main(argc, argv, "fgmcal-scalar", fgmcal::pipeline::make_scalar); }
