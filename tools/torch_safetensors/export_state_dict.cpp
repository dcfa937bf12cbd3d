// export_state_dict: writes the state_dict of a small libtorch model (a Point-MAE-like patch
// encoder stem and a pre-norm MLP block: Conv1d, BatchNorm1d, LayerNorm, Linear) to a
// safetensors file, with libtorch's own tensor bytes and no Python.
//
//   export_state_dict OUT.safetensors [SEED]
//
// Built by tests/nn/optim.cmake when libtorch is found (target gmap_export_state_dict, not part
// of `all`); gmap::io::read_safetensors / gmap::nn::load_state_dict read the result by name.
#include <cstdlib>
#include <iostream>

#include "torch_safetensors/torch_safetensors.hpp"

struct Stem : torch::nn::Module {
  torch::nn::Conv1d conv{torch::nn::Conv1dOptions(3, 16, 1)};
  torch::nn::BatchNorm1d bn{16};
  torch::nn::LayerNorm norm{torch::nn::LayerNormOptions({16})};
  torch::nn::Linear fc1{16, 32}, fc2{32, 16};
  Stem() {
    register_module("conv", conv);
    register_module("bn", bn);
    register_module("norm", norm);
    register_module("fc1", fc1);
    register_module("fc2", fc2);
  }
};

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << "usage: export_state_dict OUT.safetensors [SEED]\n";
    return 2;
  }
  torch::manual_seed(argc > 2 ? std::atoll(argv[2]) : 0);
  Stem stem;
  stem.train();
  stem.bn->forward(stem.conv->forward(torch::randn({4, 3, 32})));  // running statistics move
  gmap_tools::write_safetensors_from_torch(argv[1], gmap_tools::torch_state_dict(stem),
                                           {{"format", "pt"}, {"producer", "libtorch"}});
  std::cout << "wrote " << argv[1] << "\n";
  return 0;
}
