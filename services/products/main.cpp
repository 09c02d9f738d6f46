// fgmcal-products: the products service as a process (see fgmcal/pipeline/products.hpp).
#include "fgmcal/pipeline/main.hpp"
#include "fgmcal/pipeline/products.hpp"

int main(int argc, char** argv) {
  return fgmcal::pipeline::service_main<fgmcal::pipeline::Products>(argc, argv, "fgmcal-products", "daily calibrated FGM products");
}
