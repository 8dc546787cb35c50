// 8-bit RGB images and PNG files (stb_image_write / stb_image from Debian's libstb).
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

namespace canomap {

struct RgbImage {
  int width = 0, height = 0;
  std::vector<uint8_t> pixels;  // row-major, 3 bytes per pixel
  RgbImage() = default;
  RgbImage(int w, int h, uint8_t fill = 255) : width(w), height(h), pixels(size_t(w) * h * 3, fill) {}
  uint8_t* at(int x, int y) { return pixels.data() + (size_t(y) * width + x) * 3; }
};

void writePng(const std::filesystem::path& path, const RgbImage& image);  // atomic
RgbImage readPng(const std::filesystem::path& path);                      // InputError if unreadable

}  // namespace canomap
