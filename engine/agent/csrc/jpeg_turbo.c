/* bumble's one call into the system's libjpeg (libjpeg-turbo, the libjpeg 6.2 API): packed RGB
 * rows to a baseline JPEG with a restart marker after every MCU row. Errors come back as a
 * message instead of libjpeg's default exit(): error_exit longjmps out of libjpeg here, in C,
 * and never unwinds through Rust. Built by engine/agent/build.rs when jpeglib.h is found. */
#include <setjmp.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <jpeglib.h>

struct bumble_jpeg_error {
  struct jpeg_error_mgr mgr;
  jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

static void bumble_jpeg_error_exit(j_common_ptr cinfo) {
  struct bumble_jpeg_error *err = (struct bumble_jpeg_error *)cinfo->err;
  (*cinfo->err->format_message)(cinfo, err->message);
  longjmp(err->jump, 1);
}

/* warnings (corrupt-data notes) are decoder matters; an encoder has none worth printing */
static void bumble_jpeg_output_message(j_common_ptr cinfo) { (void)cinfo; }

/* Returns 0 and a malloc'd file in *out (free with bumble_jpeg_free) of *out_len bytes, or 1
 * and a message in `message`. `subsample` 1: 4:2:0 chroma, 0: 4:4:4. */
int bumble_jpeg_encode(const unsigned char *rgb, unsigned int width, unsigned int height,
                       int quality, int subsample, unsigned char **out, unsigned long *out_len,
                       char *message, size_t message_len) {
  struct jpeg_compress_struct cinfo;
  struct bumble_jpeg_error err;
  unsigned char *volatile buffer = NULL;
  unsigned long size = 0;
  unsigned int row;

  *out = NULL;
  *out_len = 0;
  cinfo.err = jpeg_std_error(&err.mgr);
  err.mgr.error_exit = bumble_jpeg_error_exit;
  err.mgr.output_message = bumble_jpeg_output_message;
  err.message[0] = '\0';
  if (setjmp(err.jump)) {
    if (message_len > 0) {
      strncpy(message, err.message, message_len - 1);
      message[message_len - 1] = '\0';
    }
    jpeg_destroy_compress(&cinfo);
    free(buffer);
    return 1;
  }
  jpeg_create_compress(&cinfo);
  /* room for the largest file libjpeg can write (TurboJPEG's tjBufSize bound for 4:4:4), so
   * jpeg_mem_dest never grows the buffer; pages never written are never touched */
  size = (unsigned long)((width + 15) / 16 * 16) * ((height + 15) / 16 * 16) * 6 + 2048;
  buffer = malloc(size);
  if (buffer == NULL) {
    strncpy(message, "out of memory", message_len > 0 ? message_len - 1 : 0);
    jpeg_destroy_compress(&cinfo);
    return 1;
  }
  {
    unsigned char *dest = buffer;
    jpeg_mem_dest(&cinfo, &dest, &size);
    cinfo.image_width = width;
    cinfo.image_height = height;
    cinfo.input_components = 3;
    cinfo.in_color_space = JCS_RGB;
    jpeg_set_defaults(&cinfo);
    jpeg_set_quality(&cinfo, quality, TRUE);
    if (!subsample) {
      cinfo.comp_info[0].h_samp_factor = 1;
      cinfo.comp_info[0].v_samp_factor = 1;
    }
    cinfo.restart_in_rows = 1;
    jpeg_start_compress(&cinfo, TRUE);
    for (row = 0; row < height; row++) {
      JSAMPROW line = (JSAMPROW)(rgb + (size_t)row * width * 3);
      jpeg_write_scanlines(&cinfo, &line, 1);
    }
    jpeg_finish_compress(&cinfo);
    /* had jpeg_mem_dest needed more room, it would have moved the file to a buffer of its own */
    if (dest != buffer) {
      free(buffer);
    }
    buffer = dest;
  }
  jpeg_destroy_compress(&cinfo);
  *out = buffer;
  *out_len = size;
  return 0;
}

void bumble_jpeg_free(unsigned char *p) { free(p); }
