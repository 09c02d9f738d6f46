// fgmcal-euler: see fgmcal/pipeline/services.hpp.
#include "fgmcal/pipeline/services.hpp"

int main(int argc, char** argv) { return fgmcal::pipeline::service_main(argc, argv, "fgmcal-euler", fgmcal::pipeline::make_euler); }
