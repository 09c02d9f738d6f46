// fgmcal-ingest: the ingest service as a process (see fgmcal/pipeline/ingest.hpp).
#include "fgmcal/pipeline/main.hpp"
#include "fgmcal/pipeline/ingest.hpp"

int main(int argc, char** argv) {
  return fgmcal::pipeline::service_main<fgmcal::pipeline::Ingest>(argc, argv, "fgmcal-ingest", "telemetry and index intake (spool folder, live input), archive, day completion");
}
