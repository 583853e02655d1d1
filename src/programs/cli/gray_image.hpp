#pragma once
// Reading an image file as 8-bit mono for the CLI's image commands (extract, teach).
#include <opencv2/core.hpp>

#include <string>

namespace seamtrack::cli {

/// Reads an image as 8-bit mono. Colour 8-bit images are converted; anything else is refused
/// with the reason in `why` (unreadable, not an image, not 8-bit, odd channel count).
bool read_gray(const std::string& file, cv::Mat& out, std::string& why);

}  // namespace seamtrack::cli
