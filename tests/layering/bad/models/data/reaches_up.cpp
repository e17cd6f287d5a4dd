// A data file including the training layer above it.
#include "models/data/loader.hpp"

#include "models/train/train.hpp"
